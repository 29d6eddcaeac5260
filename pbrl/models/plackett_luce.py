"""The Plackett-Luce model of a ranking of K episodes, applied to predicted returns R (README,
"Rankings of K episodes").

A strict ranking sigma (best first) has the likelihood

    P(sigma) = prod_{i=1..K} exp(R_sigma(i)) / sum_{j >= i} exp(R_sigma(j)),

one stage per place: the best of the episodes not yet placed is chosen with softmax probability.
For K = 2 its negative log is -log sigmoid(R_first - R_second), the Bradley-Terry loss of
pbrl/models/bradley_terry.py.

Answers are given as `ranks` (..., K) int: the tie group of each episode, 0 = best, equal numbers
for equal episodes, consecutive groups; an episode left out of a top-m answer has rank UNRANKED.

Ties: the tied episodes share one stage, whose target is uniform over them. The stage's loss is
the cross-entropy between that target and the softmax over the episodes not yet placed,

    (1 / |S|) sum_{i in S} (logsumexp_{j in R} R_j - R_i),   S = the tied group, R = the rest,

after which the whole group is removed. This is the Bradley-Terry tie target 0.5 (Christiano et al.
2017) carried over to K episodes: for K = 2 a tie costs 0.5 (-log sigmoid(d)) + 0.5 (-log sigmoid(-d)),
today's loss exactly, and a ranking without ties is the Plackett-Luce likelihood unchanged. (The
alternatives are worse fits here: Davidson-Luce adds a tie parameter and for K = 2 is not the
Bradley-Terry tie target; summing over the orders of a tied group gives a tie of two no information
at all.) A group of one costs nothing at the last stage, so a full ranking has K - 1 informative stages.

Top-m answers: the unranked episodes stay in every stage's denominator (they are worse than each
ranked one) but get no stage of their own.

`pairwise_loss` is the comparison the issue asks for: each of the K(K-1)/2 implied pairs as a
Bradley-Terry pair (a ranked episode beats an unranked one; equal ranks are a tie; two unranked
episodes imply nothing), summed per ranking. The torch-free parts (the implied pairs, their targets
and a model's hits on them, every order's log-probability) are in pbrl/models/rank_math.py.
"""

from __future__ import annotations

import torch

from pbrl.models.rank_math import pair_index, pair_targets

_FILL = -1e30  # stands in for -inf in masked logsumexps: finite, so no NaN gradient from an empty stage


def loss(returns: torch.Tensor, ranks: torch.Tensor) -> torch.Tensor:
    """Negative log-likelihood per ranking (...,) from returns (..., K) and ranks (..., K) (module docstring)."""
    k = returns.shape[-1]
    total = torch.zeros(returns.shape[:-1], dtype=returns.dtype)
    for stage in range(k):
        rest = ranks >= stage
        chosen = ranks == stage
        lse = torch.logsumexp(torch.where(rest, returns, torch.full_like(returns, _FILL)), dim=-1, keepdim=True)
        n = chosen.sum(dim=-1)
        cost = torch.where(chosen, lse - returns, torch.zeros_like(returns)).sum(dim=-1)
        total = total + torch.where(n > 0, cost / n.clamp(min=1), torch.zeros_like(cost))
    return total


def pairwise_loss(returns: torch.Tensor, ranks: torch.Tensor) -> torch.Tensor:
    """Sum of the Bradley-Terry losses of every implied pair, per ranking (...,)."""
    i, j = pair_index(returns.shape[-1])
    target = torch.from_numpy(pair_targets(ranks.numpy())).to(returns.dtype)
    known = ~torch.isnan(target)
    d = returns[..., i] - returns[..., j]
    each = torch.nn.functional.binary_cross_entropy_with_logits(d, torch.where(known, target, 0.5), reduction="none")
    return torch.where(known, each, torch.zeros_like(each)).sum(dim=-1)
