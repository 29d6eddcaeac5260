"""The ordinal model of graded pairs: probabilities by hand, normalised, stable in the tails."""

from __future__ import annotations

import math

import torch

from pbrl.models import ordinal


def sig(x: float) -> float:
    return 1.0 / (1.0 + math.exp(-x))


def test_probabilities_by_hand_and_they_sum_to_one():
    tau = torch.tensor([0.5, 1.5, 3.0], dtype=torch.float64)
    d = torch.tensor([0.3, -2.0, 4.0], dtype=torch.float64)
    probs = ordinal.probabilities(d, tau)  # y = -3 .. 3
    assert torch.allclose(probs.sum(-1), torch.ones(3, dtype=torch.float64))
    edges = [-math.inf, -3.0, -1.5, -0.5, 0.5, 1.5, 3.0, math.inf]
    for b, dv in enumerate(d.tolist()):
        for y in range(7):
            hi = 1.0 if edges[y + 1] == math.inf else sig(edges[y + 1] - dv)
            lo = 0.0 if edges[y] == -math.inf else sig(edges[y] - dv)
            assert abs(probs[b, y].item() - (hi - lo)) < 1e-12


def test_cutpoints_increase_and_start_at_one_two_three():
    tau = ordinal.cutpoints(ordinal.initial_raw(2, 3))
    assert torch.allclose(tau, torch.tensor([[1.0, 2.0, 3.0]] * 2))
    assert (torch.diff(ordinal.cutpoints(torch.randn(5, 3)), dim=-1) > 0).all()


def test_tails_are_stable_with_finite_gradients():
    tau = torch.tensor([1.0, 2.0], dtype=torch.float64)
    d = torch.tensor([60.0, -60.0, 60.0, -60.0, 0.0], dtype=torch.float64, requires_grad=True)
    y = torch.tensor([-2, 2, 1, -1, 0])  # four sure mistakes and one middle answer
    lp = ordinal.log_prob(d, y, tau)
    # far in a tail, log(sigmoid(a) - sigmoid(b)) -> log sigmoid(a) + log(1 - exp(b - a)) with sigmoid(x) ~ e^x
    expected = [-60 - 2 + 0.0, -60 - 2, -60 + 2 + math.log1p(-math.exp(-1)), -60 + 2 + math.log1p(-math.exp(-1))]
    for got, want in zip(lp[:4].tolist(), expected):
        assert abs(got - want) < 1e-9
    assert abs(lp[4].item() - math.log(sig(1.0) - sig(-1.0))) < 1e-12
    lp.sum().backward()
    assert torch.isfinite(d.grad).all() and (d.grad[[0, 2]] < 0).all() and (d.grad[[1, 3]] > 0).all()
