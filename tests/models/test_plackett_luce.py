"""The Plackett-Luce ranking loss against hand computations; for K = 2 it is the Bradley-Terry loss."""

from __future__ import annotations

import math

import numpy as np
import torch

from pbrl.models import bradley_terry as bt
from pbrl.models import plackett_luce as pl
from pbrl.models import rank_math

U = rank_math.UNRANKED


def _lse(*x: float) -> float:
    return math.log(sum(math.exp(v) for v in x))


def test_strict_ranking_by_hand():
    r = torch.tensor([1.0, 0.0, -0.5], dtype=torch.float64)
    ranks = torch.tensor([0, 2, 1])  # order: position 0, then 2, then 1
    # stage 1: 0 chosen from {0, 1, 2}; stage 2: 2 chosen from {1, 2}; stage 3: 1 alone (costs nothing)
    expected = (_lse(1.0, 0.0, -0.5) - 1.0) + (_lse(0.0, -0.5) - (-0.5))
    assert abs(float(pl.loss(r, ranks)) - expected) < 1e-12


def test_tied_group_shares_a_stage_and_top_m_leaves_the_rest_in_the_denominator():
    r = torch.tensor([0.3, -0.2, 0.9, 0.1], dtype=torch.float64)
    tie_top = torch.tensor([0, 0, 1, 2])  # {0, 1} equal and best, then 2, then 3
    lse_all = _lse(0.3, -0.2, 0.9, 0.1)
    expected = 0.5 * ((lse_all - 0.3) + (lse_all - (-0.2))) + (_lse(0.9, 0.1) - 0.9)
    assert abs(float(pl.loss(r, tie_top)) - expected) < 1e-12
    top1 = torch.tensor([U, U, 0, U])  # only the best: position 2
    assert abs(float(pl.loss(r, top1)) - (lse_all - 0.9)) < 1e-12
    top2_tie_last = torch.tensor([1, 1, 0, U])  # 2 best, then {0, 1} tied, 3 unranked (below both)
    expected = (lse_all - 0.9) + 0.5 * ((_lse(0.3, -0.2, 0.1) - 0.3) + (_lse(0.3, -0.2, 0.1) - (-0.2)))
    assert abs(float(pl.loss(r, top2_tie_last)) - expected) < 1e-12
    all_tied = torch.tensor([0, 0, 0, 0])
    assert abs(float(pl.loss(r, all_tied)) - np.mean([lse_all - v for v in (0.3, -0.2, 0.9, 0.1)])) < 1e-12


def test_k2_is_the_bradley_terry_loss():
    rng = np.random.default_rng(0)
    for dtype, tol in ((torch.float64, 1e-12), (torch.float32, 2e-6)):
        d = np.concatenate([rng.normal(0, 3, 300), [0.0, 50.0, -50.0, 90.0, -90.0]])
        g_a = torch.tensor(rng.normal(0, 10, d.size) + d, dtype=dtype)
        g_b = g_a - torch.tensor(d, dtype=dtype)
        target = torch.tensor(rng.choice([1.0, 0.0, 0.5], d.size), dtype=dtype)
        ranks = torch.stack([torch.where(target == 0.0, 1, 0), torch.where(target == 1.0, 1, 0)], dim=-1)  # tie: both 0
        returns = torch.stack([g_a, g_b], dim=-1)
        bt_each = torch.nn.functional.binary_cross_entropy_with_logits(g_a - g_b, target, reduction="none")
        torch.testing.assert_close(pl.loss(returns, ranks), bt_each, rtol=tol, atol=tol)
        torch.testing.assert_close(pl.pairwise_loss(returns, ranks), bt_each, rtol=tol, atol=tol)
        torch.testing.assert_close(pl.loss(returns, ranks).mean(), bt.loss(g_a, g_b, target), rtol=tol, atol=tol)


def test_pairwise_split_by_hand():
    r = torch.tensor([0.3, -0.2, 0.9, 0.1], dtype=torch.float64)
    sp = lambda x: math.log1p(math.exp(x))  # -log sigmoid(-x)
    full = torch.tensor([1, 3, 0, 2])  # 2 > 0 > 3 > 1
    pairs = [(2, 0), (2, 3), (2, 1), (0, 3), (0, 1), (3, 1)]  # winner, loser
    expected = sum(sp(r[l].item() - r[w].item()) for w, l in pairs)
    assert abs(float(pl.pairwise_loss(r, full)) - expected) < 1e-12
    top1 = torch.tensor([U, U, 0, U])  # 2 beats each of the others; the others imply nothing among themselves
    expected = sum(sp(r[l].item() - r[2].item()) for l in (0, 1, 3))
    assert abs(float(pl.pairwise_loss(r, top1)) - expected) < 1e-12
    tie = torch.tensor([0, 0, 1, 1])  # {0, 1} > {2, 3}: two ties and four wins
    expected = 0.5 * (sp(r[1].item() - r[0].item()) + sp(r[0].item() - r[1].item()))
    expected += 0.5 * (sp(r[3].item() - r[2].item()) + sp(r[2].item() - r[3].item()))
    expected += sum(sp(r[l].item() - r[w].item()) for w in (0, 1) for l in (2, 3))
    assert abs(float(pl.pairwise_loss(r, tie)) - expected) < 1e-12


def test_probabilities_of_all_orders_and_a_batch():
    r = np.array([[1.0, 0.0, -0.5], [2.0, 2.0, 2.0]])
    perms = rank_math.orders(3)
    p = np.exp(rank_math.log_prob_orders(r, perms))
    assert np.allclose(p.sum(axis=1), 1.0) and np.allclose(p[1], 1 / 6)
    w = np.exp(r[0])
    by_hand = w[2] / w.sum() * w[0] / (w[0] + w[1])  # order (2, 0, 1)
    assert abs(p[0, [tuple(x) for x in perms].index((2, 0, 1))] - by_hand) < 1e-12
    batch = torch.tensor(np.stack([r[0], r[0][::-1].copy()]))  # the torch loss broadcasts over leading dims
    ranks = torch.tensor([[2, 1, 0], [0, 1, 2]])
    assert np.allclose(pl.loss(batch, ranks).numpy(), -np.log([p[0, 5], p[0, 5]]))


def test_gradients_are_finite_with_empty_stages():
    r = torch.tensor([[0.5, 0.5, -1.0, 3.0]], requires_grad=True)
    ranks = torch.tensor([[0, 0, U, U]])  # one stage; the others are empty
    pl.loss(r, ranks).sum().backward()
    assert torch.isfinite(r.grad).all()
    expected = torch.softmax(r.detach(), -1)[0] - torch.tensor([0.5, 0.5, 0.0, 0.0])  # d CE / d logits
    torch.testing.assert_close(r.grad[0], expected)
