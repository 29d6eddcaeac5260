"""Which K episodes of this generation's N training episodes are ranked next (query.k > 2; the pair
version, whose definitions these reduce to for K = 2, is pbrl/feedback/query.py).

uniform: K distinct episodes drawn uniformly, shown in a uniformly random order (score NaN).
disagreement: the candidate set with the largest mean, over its K(K-1)/2 implied pairs, of the
    standard deviation over the members of P_k(i > j) = sigmoid(G_k,i - G_k,j).
entropy: the candidate set with the largest entropy (nats) of the members' mean Plackett-Luce
    distribution over the K! strict rankings.
Candidates: `query.candidates` distinct K-sets drawn uniformly without replacement from the C(N, K)
(null: all of them), each shown in a uniformly random order; every asked set is the best remaining
candidate. All draws come from the run's "query" stream.
"""

from __future__ import annotations

import itertools
import math

import numpy as np

from pbrl.feedback.query import pair_probabilities
from pbrl.models.rank_math import log_prob_orders, orders, pair_index


def uniform_set(rng: np.random.Generator, n: int, k: int) -> np.ndarray:
    """k distinct indices in [0, n) (k,), uniform over the ordered k-tuples."""
    return rng.choice(n, size=k, replace=False)


def disagreement(members: np.ndarray, sets: np.ndarray) -> np.ndarray:
    """members (M, N) predicted returns, sets (S, K) -> (S,) mean over implied pairs of the std over members."""
    i, j = pair_index(sets.shape[1])
    a, b = sets[:, i].ravel(), sets[:, j].ravel()
    return pair_probabilities(members, a, b).std(axis=0).reshape(sets.shape[0], -1).mean(axis=1)


def entropy(members: np.ndarray, sets: np.ndarray, chunk: int = 256) -> np.ndarray:
    """(S,) entropy in nats of the members' mean Plackett-Luce distribution over the K! orders
    (computed `chunk` sets at a time: K = 6 has 720 orders)."""
    perms, out = orders(sets.shape[1]), []
    for start in range(0, sets.shape[0], chunk):
        p = np.exp(log_prob_orders(members[:, sets[start : start + chunk]], perms)).mean(axis=0)  # (S', K!)
        with np.errstate(divide="ignore", invalid="ignore"):
            out.append(-np.where(p > 0, p * np.log(p), 0.0).sum(axis=1))
    return np.concatenate(out) if out else np.zeros(0)


SCORES = {"disagreement": disagreement, "entropy": entropy}


ENUMERATE = 200_000  # up to this many k-sets are listed and drawn from; more are drawn one by one


def _candidates(rng: np.random.Generator, n: int, k: int, candidates: int | None) -> np.ndarray:
    """`candidates` distinct k-sets (sorted rows, (S, k)), uniform without replacement; None: all C(n, k)."""
    total = math.comb(n, k)
    if total <= ENUMERATE:
        sets = np.array(list(itertools.combinations(range(n), k)), dtype=np.int64)
        return (
            sets
            if candidates is None or candidates >= total
            else sets[np.sort(rng.choice(total, candidates, replace=False))]
        )
    seen: dict[tuple, None] = {}  # insertion-ordered; a repeat is drawn again
    while len(seen) < candidates:
        seen.setdefault(tuple(sorted(rng.choice(n, k, replace=False).tolist())), None)
    return np.array(list(seen), dtype=np.int64)


class SetSelector:
    """The query method for one generation: `next()` gives (positions (K,), score) one at a time."""

    def __init__(
        self, name: str, candidates: int | None, k: int, rng: np.random.Generator, members: np.ndarray | None, n: int
    ):
        self.name, self.rng, self.n, self.k = name, rng, n, k
        if name == "uniform":
            return
        sets = _candidates(rng, n, k, candidates)
        sets = np.take_along_axis(
            sets, np.argsort(rng.random(sets.shape), axis=1), axis=1
        )  # each shown in a random order
        score = SCORES[name](members, sets)
        best = np.argsort(-score, kind="stable")  # best first; ties keep candidate order
        self._sets, self._score, self._next = sets[best], score[best], 0

    def next(self) -> tuple[np.ndarray, float]:
        """The next set to ask and its score (NaN for uniform). Candidates used up: uniform sets."""
        if self.name == "uniform" or self._next >= self._sets.shape[0]:
            return uniform_set(self.rng, self.n, self.k), math.nan
        i = self._next
        self._next += 1
        return self._sets[i], float(self._score[i])
