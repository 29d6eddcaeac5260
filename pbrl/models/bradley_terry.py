"""The Bradley-Terry preference model of equation (2), applied to predicted returns.

P(a > b) = 1 / (1 + exp(G_b - G_a)) = sigmoid(G_a - G_b). Labels are the probability that the
first episode is preferred: 1 (first), 0 (second), 0.5 (tie, as in Christiano et al. 2017).
"""

from __future__ import annotations

import math

import numpy as np
import torch

LABELS = {"first": 1.0, "second": 0.0, "tie": 0.5}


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


def correct(p_first: np.ndarray, target: np.ndarray) -> np.ndarray:
    """1 where the prediction favours the label, 0 where it favours the other, 0.5 at p = 0.5 exactly;
    NaN for ties, which no prediction can get right or wrong (they are left out of accuracy)."""
    p_first, target = np.asarray(p_first, dtype=np.float64), np.asarray(target, dtype=np.float64)
    out = np.where(p_first == 0.5, 0.5, ((p_first > 0.5) == (target > 0.5)).astype(np.float64))
    return np.where(target == 0.5, np.nan, out)
