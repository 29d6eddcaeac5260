"""pbrl.models.rank_math, the torch-free arithmetic that the analysis rebuilds accuracies and fits
from, against independent expectations: the Plackett-Luce NLL against the torch loss the models
train with, the pair hits against a loop over pairs with the Bradley-Terry probability, Kendall's
tau-b against its textbook count, on random rankings with ties, top-m answers and equal predictions."""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import torch

from pbrl.feedback import ranking
from pbrl.models import bradley_terry as bt
from pbrl.models import plackett_luce as pl
from pbrl.models import rank_math


def random_answers(rng, n: int, k: int):
    """(predicted (n, k) with some equal values, ranks (n, k): tie groups, some top-m cut)."""
    predicted = np.round(rng.normal(size=(n, k)), 1)
    out = np.empty((n, k), dtype=np.int64)
    for row in range(n):
        order, groups = ranking.oracle(np.round(rng.normal(size=k), 0))
        order, groups = ranking.cut_top(order, groups, int(rng.integers(1, k + 1)) if rng.random() < 0.3 else None)
        out[row] = rank_math.UNRANKED
        out[row, order] = groups
    return predicted, out


def test_nll_equals_the_torch_loss_the_models_train_with():
    rng = np.random.default_rng(0)
    for k in (2, 3, 4, 6):
        predicted, r = random_answers(rng, 200, k)
        want = pl.loss(torch.from_numpy(predicted), torch.from_numpy(r)).numpy()
        np.testing.assert_allclose(rank_math.nll(predicted, r), want, rtol=1e-12, atol=1e-12)


def test_pair_hits_equal_a_loop_over_the_implied_pairs():
    rng = np.random.default_rng(1)
    for k in (2, 3, 5):
        predicted, r = random_answers(rng, 50, k)
        hits = rank_math.pair_hits(predicted, r)
        pairs = [(i, j) for i in range(k) for j in range(i + 1, k)]
        for row in range(50):
            for col, (i, j) in enumerate(pairs):
                a, b = r[row, i], r[row, j]
                if a == b:  # a tie, or two unranked episodes: no hit either way
                    assert math.isnan(hits[row, col])
                    continue
                p = float(bt.prob_first(torch.tensor(predicted[row, i]), torch.tensor(predicted[row, j])))
                assert hits[row, col] == (0.5 if p == 0.5 else float((p > 0.5) == (a < b)))


def test_kendall_tau_b_by_its_counts():
    rng = np.random.default_rng(2)
    for _ in range(30):
        n = int(rng.integers(3, 9))
        x, y = np.round(rng.normal(size=n)), np.round(rng.normal(size=n))
        pairs = [(i, j) for i in range(n) for j in range(i + 1, n)]
        conc = sum((x[i] - x[j]) * (y[i] - y[j]) > 0 for i, j in pairs)
        disc = sum((x[i] - x[j]) * (y[i] - y[j]) < 0 for i, j in pairs)
        untied_x = sum(x[i] != x[j] for i, j in pairs)
        untied_y = sum(y[i] != y[j] for i, j in pairs)
        got = rank_math.kendall_tau(x, y)
        if untied_x == 0 or untied_y == 0:
            assert math.isnan(got)
        else:
            assert abs(got - (conc - disc) / math.sqrt(untied_x * untied_y)) < 1e-12


def test_equivalents_and_labels_by_hand():
    assert [rank_math.equivalents(4, None), rank_math.equivalents(4, 2), rank_math.equivalents(2, None)] == [3, 2, 1]
    assert rank_math.LABELS == {"first": 1.0, "second": 0.0, "tie": 0.5}


def test_importing_it_loads_no_torch():
    code = "import sys, pbrl.models.rank_math; print('torch' in sys.modules)"
    assert (
        subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.strip()
        == "False"
    )
