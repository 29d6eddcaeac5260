"""Which pair of this generation's N training episodes is asked next (config group `query`).

uniform: two distinct episodes drawn uniformly, one pair at a time (the paper's setting; score NaN).
disagreement: the candidate pair with the largest standard deviation over the K members of
    P_k(a > b) = sigmoid(G_k,a - G_k,b) (Christiano et al. 2017's ensemble criterion).
entropy: the candidate pair with the largest binary entropy (nats) of the members' mean P.
Candidates: `query.candidates` distinct unordered pairs drawn uniformly without replacement from
the N(N-1)/2 (null: all of them), each oriented (which is "a") by a fair coin; every asked pair is
the best remaining candidate. All draws come from the run's "query" stream.

`uniform_pair` is also what the early-stopping schedule's probes use (pbrl/feedback/schedule.py).
"""

from __future__ import annotations

import math

import numpy as np


def uniform_pair(rng: np.random.Generator, n: int) -> tuple[int, int]:
    """Two distinct indices in [0, n), uniform over the n(n-1) ordered pairs."""
    i = int(rng.integers(n))
    j = int(rng.integers(n - 1))
    return i, j + (j >= i)  # uniform over the other n - 1 episodes


def pair_probabilities(members: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """members (K, N) predicted returns; a, b (M,) -> P_k(a > b) (K, M)."""
    with np.errstate(over="ignore"):  # exp overflows to inf for a sure pair: P = 0, as it should
        return 1.0 / (1.0 + np.exp(members[:, b] - members[:, a]))


def disagreement(members: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(M,) standard deviation over members (ddof 0) of P_k(a > b)."""
    return pair_probabilities(members, a, b).std(axis=0)


def entropy(members: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(M,) binary entropy in nats of the members' mean P(a > b); 0 at P = 0 or 1."""
    p = pair_probabilities(members, a, b).mean(axis=0)
    with np.errstate(divide="ignore", invalid="ignore"):
        h = -(p * np.log(p) + (1 - p) * np.log1p(-p))
    return np.nan_to_num(h, nan=0.0)


SCORES = {"disagreement": disagreement, "entropy": entropy}


class Selector:
    """The query method for one generation: `next()` gives (a, b, score) pairs one at a time."""

    def __init__(self, name: str, candidates: int | None, rng: np.random.Generator, members: np.ndarray | None, n: int):
        self.name, self.rng, self.n = name, rng, n
        if name == "uniform":
            return
        iu, ju = np.triu_indices(n, k=1)
        total = iu.shape[0]
        pick = (
            np.arange(total)
            if candidates is None or candidates >= total
            else np.sort(rng.choice(total, candidates, replace=False))
        )
        a, b = iu[pick], ju[pick]
        flip = rng.random(pick.shape[0]) < 0.5
        a, b = np.where(flip, b, a), np.where(flip, a, b)
        score = SCORES[name](members, a, b)
        order = np.argsort(-score, kind="stable")  # best first; ties keep candidate order
        self._a, self._b, self._score, self._next = a[order], b[order], score[order], 0

    def next(self) -> tuple[int, int, float]:
        """The next pair to ask and its score (NaN for uniform). Candidates used up: uniform pairs."""
        if self.name == "uniform" or self._next >= self._a.shape[0]:
            i, j = uniform_pair(self.rng, self.n)
            return i, j, math.nan
        k = self._next
        self._next += 1
        return int(self._a[k]), int(self._b[k]), float(self._score[k])
