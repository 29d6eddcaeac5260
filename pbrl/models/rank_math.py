"""The arithmetic of labels, rankings and their implied pairs, in numpy and without torch, so that
the analysis can rebuild accuracies from a log without importing the models that train on them
(pbrl/models/bradley_terry.py, pbrl/models/plackett_luce.py).

    LABELS, correct          a label's target (first 1, second 0, tie 0.5) and a prediction's correctness
    UNRANKED                 the rank of an episode a top-m answer leaves out
    pair_index, pair_targets the K(K-1)/2 implied pairs of a ranking and their targets
    pair_hits                a model's correctness on those pairs
    orders, log_prob_orders  every strict ranking of K, and its Plackett-Luce log-probability
    nll                      the Plackett-Luce negative log-likelihood of answers with ties and top-m
                             cuts (plackett_luce.loss's formula, in float64 numpy: what the analysis
                             rebuilds a model's fit from)
    equivalents              the preferences a ranking counts for
    kendall_tau              Kendall's tau-b between two score vectors
"""

from __future__ import annotations

import itertools
import math

import numpy as np

LABELS = {"first": 1.0, "second": 0.0, "tie": 0.5}
UNRANKED = 1 << 30  # the rank of an episode a top-m answer leaves out
_FILL = -1e30  # the masked entries of a stage's logsumexp (as in pbrl.models.plackett_luce)


def correct(p_first: np.ndarray, target: np.ndarray) -> np.ndarray:
    """1 where the prediction favours the label, 0 where it favours the other, 0.5 at p = 0.5 exactly;
    NaN for ties, which no prediction can get right or wrong (they are left out of accuracy)."""
    p_first, target = np.asarray(p_first, dtype=np.float64), np.asarray(target, dtype=np.float64)
    out = np.where(p_first == 0.5, 0.5, ((p_first > 0.5) == (target > 0.5)).astype(np.float64))
    return np.where(target == 0.5, np.nan, out)


def pair_index(k: int) -> tuple[np.ndarray, np.ndarray]:
    """The K(K-1)/2 pairs (i < j) of positions, as two (P,) arrays in row-major order."""
    i, j = np.triu_indices(k, k=1)
    return i, j


def pair_targets(ranks: np.ndarray) -> np.ndarray:
    """ranks (..., K) -> (..., P) float64 for the pairs of `pair_index`: 1 if i ranks above j, 0 below,
    0.5 for a tie, NaN when both are unranked (nothing implied)."""
    r = np.asarray(ranks)
    i, j = pair_index(r.shape[-1])
    a, b = r[..., i], r[..., j]
    out = np.where(a < b, 1.0, np.where(a > b, 0.0, 0.5))
    return np.where((a == UNRANKED) & (b == UNRANKED), np.nan, out)


def pair_hits(predicted: np.ndarray, ranks: np.ndarray) -> np.ndarray:
    """The model's correctness on every implied pair (`correct`: 1, 0, 0.5 at equal predictions; NaN
    for ties and for two unranked episodes): predicted (..., K), ranks (..., K) -> (..., P)."""
    i, j = pair_index(np.shape(ranks)[-1])
    p = np.asarray(predicted, dtype=np.float64)
    with np.errstate(over="ignore"):
        prob = 1.0 / (1.0 + np.exp(p[..., j] - p[..., i]))
    target = pair_targets(ranks)
    hit = correct(prob, np.nan_to_num(target, nan=0.5))
    return np.where(np.isnan(target), np.nan, hit)


def orders(k: int) -> np.ndarray:
    """All k! strict rankings (k!, k) int64 of positions, best first, in lexicographic order."""
    return np.array(list(itertools.permutations(range(k))), dtype=np.int64)


def log_prob_orders(returns: np.ndarray, perms: np.ndarray) -> np.ndarray:
    """returns (..., K), perms (P, K) strict rankings -> (..., P) float64 Plackett-Luce log-probabilities."""
    r = np.asarray(returns, dtype=np.float64)[..., perms]  # (..., P, K), best first
    tail = np.logaddexp.accumulate(r[..., ::-1], axis=-1)[..., ::-1]  # logsumexp of places i..K-1
    return (r - tail).sum(axis=-1)


def _logsumexp(x: np.ndarray) -> np.ndarray:
    """Over the last axis, keeping it (torch.logsumexp's formula: the max, plus the log of the shifted sum)."""
    top = x.max(axis=-1, keepdims=True)
    return top + np.log(np.exp(x - top).sum(axis=-1, keepdims=True))


def nll(returns: np.ndarray, ranks: np.ndarray) -> np.ndarray:
    """Negative log-likelihood per ranking (...,) from returns (..., K) and ranks (..., K): one stage
    per tie group, its target uniform over the group; unranked episodes only in the denominators."""
    returns, ranks = np.asarray(returns, dtype=np.float64), np.asarray(ranks)
    total = np.zeros(returns.shape[:-1], dtype=np.float64)
    for stage in range(returns.shape[-1]):
        rest, chosen = ranks >= stage, ranks == stage
        lse = _logsumexp(np.where(rest, returns, _FILL))
        n = chosen.sum(axis=-1)
        cost = np.where(chosen, lse - returns, 0.0).sum(axis=-1)
        total = total + np.where(n > 0, cost / np.maximum(n, 1), 0.0)
    return total


def equivalents(k: int, top: int | None) -> int:
    """The preferences a ranking query counts for (teacher effort, training steps): K - 1 for a full
    ranking of K (its Plackett-Luce stages; a pair is 1), m for a top-m one."""
    return top if top else k - 1


def kendall_tau(x: np.ndarray, y: np.ndarray) -> float:
    """Kendall's tau-b between two score vectors (n,) (higher = better; ties allowed); NaN when
    either is constant."""
    x, y = np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64)
    i, j = np.triu_indices(x.shape[0], k=1)
    sx, sy = np.sign(x[i] - x[j]), np.sign(y[i] - y[j])
    n0 = i.shape[0]
    tx, ty = (sx == 0).sum(), (sy == 0).sum()
    denom = math.sqrt((n0 - tx) * (n0 - ty))
    return float((sx * sy).sum() / denom) if denom > 0 else math.nan
