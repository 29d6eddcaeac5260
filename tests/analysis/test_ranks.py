"""analysis.metrics.ranks, the torch-free arithmetic of the analysis, against pbrl's own (torch)
implementations on random rankings with ties, top-m answers and equal predictions."""

from __future__ import annotations

import numpy as np
import torch

from analysis.metrics import ranks
from pbrl.feedback import ranking
from pbrl.models import bradley_terry, plackett_luce


def random_answers(rng, n: int, k: int):
    """(predicted (n, k) with some equal values, ranks (n, k): tie groups, some top-m cut)."""
    predicted = np.round(rng.normal(size=(n, k)), 1)
    out = np.empty((n, k), dtype=np.int64)
    for row in range(n):
        order, groups = ranking.oracle(np.round(rng.normal(size=k), 0))
        order, groups = ranking.cut_top(order, groups, int(rng.integers(1, k + 1)) if rng.random() < 0.3 else None)
        out[row] = plackett_luce.UNRANKED
        out[row, order] = groups
    return predicted, out


def test_the_constants_are_pbrls():
    assert ranks.LABELS == bradley_terry.LABELS and ranks.UNRANKED == plackett_luce.UNRANKED


def test_loss_and_pairs_equal_pbrls_torch_versions():
    rng = np.random.default_rng(0)
    for k in (2, 3, 4, 6):
        predicted, r = random_answers(rng, 200, k)
        want = plackett_luce.loss(torch.from_numpy(predicted), torch.from_numpy(r)).numpy()
        np.testing.assert_allclose(ranks.loss(predicted, r), want, rtol=1e-12, atol=1e-12)
        np.testing.assert_array_equal(ranks.pair_targets(r), plackett_luce.pair_targets(r))
        np.testing.assert_array_equal(ranks.pair_hits(predicted, r), plackett_luce.pair_hits(predicted, r))
        perms = plackett_luce.orders(k)
        np.testing.assert_array_equal(
            ranks.log_prob_orders(predicted, perms), plackett_luce.log_prob_orders(predicted, perms)
        )
        for row in range(20):
            a, b = ranks.kendall_tau(predicted[row], r[row]), ranking.kendall_tau(predicted[row], r[row])
            assert a == b or (np.isnan(a) and np.isnan(b))
        for top in (None, 1, k - 1):
            assert ranks.equivalents(k, top) == ranking.equivalents(k, top)


def test_correct_equals_pbrls():
    rng = np.random.default_rng(1)
    p = np.concatenate([rng.random(100), [0.5, 0.5, 0.0, 1.0]])
    target = rng.choice([0.0, 0.5, 1.0], size=len(p))
    np.testing.assert_array_equal(ranks.correct(p, target), bradley_terry.correct(p, target))
