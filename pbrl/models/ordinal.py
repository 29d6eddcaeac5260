"""The ordinal (cumulative-logit) model of a graded pair, applied to predicted returns (README,
"Graded preferences").

An answer is a signed grade y in {-G, .., G}: +g means "a is better than b with strength g", -g the
same for b, 0 "equal". With d = R_a - R_b and G learned cutpoints 0 < tau_1 < .. < tau_G,

    P(y) = sigmoid(u_y - d) - sigmoid(l_y - d),

where (l_y, u_y) is y's interval of the latent d + logistic noise: (tau_g, tau_{g+1}) for y = +g,
(-tau_1, tau_1) for 0, (-tau_{g+1}, -tau_g) for -g, and tau_{G+1} = inf (McCullagh 1980's
proportional-odds model, symmetric in a and b).

Why this and not a margin loss (Llama 2's -log sigmoid(d - m(grade))): it is a likelihood of the
answer itself, so every grade, "equal" included, has a probability, and loss and calibration mean
what they mean for pairs; with one category per side and no "equal" it is sigmoid(d), Bradley-Terry
exactly; with "equal" as the middle band it is Rao and Kupper's (1967) tie model, graded. The
cutpoints are learned, one set per ensemble member, because the teacher's thresholds are in true-
return units while the model's returns have an arbitrary scale: tau_g = sum_{h<=g} softplus(c_h),
started at tau_g = g.
"""

from __future__ import annotations

import math

import torch

_BIG = 1e6  # stands in for the infinite outer cutpoint: finite, so torch.where has no NaN gradient


def _log_sigmoid_diff(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """log(sigmoid(a) - sigmoid(b)) for a > b, stable in both tails (uses sigmoid(x) = 1 - sigmoid(-x))."""
    lower = torch.nn.functional.logsigmoid
    flip = (a + b) > 0  # both large: 1 - sigmoid(-b) - (1 - sigmoid(-a)) = sigmoid(-b) - sigmoid(-a)
    hi = torch.where(flip, -b, a)
    lo = torch.where(flip, -a, b)
    x = lower(lo) - lower(hi)  # <= 0
    log1mexp = torch.where(x > -math.log(2), torch.log(-torch.expm1(x)), torch.log1p(-torch.exp(x)))
    return lower(hi) + log1mexp


def cutpoints(raw: torch.Tensor) -> torch.Tensor:
    """(..., G) unconstrained -> (..., G) increasing positive cutpoints tau."""
    return torch.cumsum(torch.nn.functional.softplus(raw), dim=-1)


def initial_raw(members: int, grades: int) -> torch.Tensor:
    """(members, G) raw parameters giving tau_g = g."""
    return torch.full((members, grades), math.log(math.expm1(1.0)))


def log_prob(d: torch.Tensor, signed: torch.Tensor, tau: torch.Tensor) -> torch.Tensor:
    """log P(y) (..., B) for differences d (..., B), signed grades y (..., B) int and cutpoints tau (..., G)
    (the same leading dims, or none)."""
    g = tau.shape[-1]
    edges = torch.cat(
        [-_BIG * torch.ones_like(tau[..., :1]), -tau.flip(-1), tau, _BIG * torch.ones_like(tau[..., :1])], dim=-1
    )  # (..., 2G + 2)
    pos = (signed + g).long()  # category 0 .. 2G, lowest first
    low = torch.gather(edges, -1, pos)
    high = torch.gather(edges, -1, pos + 1)
    return _log_sigmoid_diff(high - d, low - d)


def probabilities(d: torch.Tensor, tau: torch.Tensor) -> torch.Tensor:
    """(..., B) differences, (..., G) cutpoints -> (..., B, 2G + 1) probabilities of y = -G .. G."""
    g = tau.shape[-1]
    ys = torch.arange(-g, g + 1)
    return torch.stack([log_prob(d, torch.full_like(d, int(y), dtype=torch.long), tau).exp() for y in ys], dim=-1)
