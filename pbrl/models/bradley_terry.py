"""The Bradley-Terry preference model of equation (2), applied to predicted returns.

P(a > b) = 1 / (1 + exp(G_b - G_a)) = sigmoid(G_a - G_b). Labels are the probability that the
first episode is preferred: 1 (first), 0 (second), 0.5 (tie, as in Christiano et al. 2017;
`pbrl.models.rank_math.LABELS`, with `correct`, the torch-free scoring of a prediction).
"""

from __future__ import annotations

import math

import torch


def prob_first(return_a: torch.Tensor, return_b: torch.Tensor) -> torch.Tensor:
    return torch.sigmoid(return_a - return_b)


def loss(return_a: torch.Tensor, return_b: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """Mean cross-entropy between the predicted preference and the label (B,) in {0, 0.5, 1}.

    binary_cross_entropy_with_logits on the return difference is the stable form of
    -[y log sigmoid(d) + (1 - y) log sigmoid(-d)] (no exp overflow for large |d|).
    """
    return torch.nn.functional.binary_cross_entropy_with_logits(return_a - return_b, target)


def member_losses(
    return_a: torch.Tensor, return_b: torch.Tensor, target: torch.Tensor, label_noise: float = 0.0
) -> torch.Tensor:
    """Each member's mean cross-entropy (K,) from returns and labels (K, B).

    label_noise eps_n > 0 is the noise-aware model of imitation's preference model: the teacher
    answers at random with probability eps_n, so P(a > b) = eps_n / 2 + (1 - eps_n) sigmoid(G_a - G_b).
    Its logs are taken as logaddexp(log(eps_n / 2), log(1 - eps_n) + logsigmoid(+-d)): no overflow.
    """
    d = return_a - return_b
    if label_noise == 0.0:
        return torch.nn.functional.binary_cross_entropy_with_logits(d, target, reduction="none").mean(dim=-1)
    floor, keep = math.log(label_noise / 2), math.log1p(-label_noise)
    log_p = torch.logaddexp(torch.full_like(d, floor), keep + torch.nn.functional.logsigmoid(d))
    log_q = torch.logaddexp(torch.full_like(d, floor), keep + torch.nn.functional.logsigmoid(-d))
    return -(target * log_p + (1 - target) * log_q).mean(dim=-1)
