"""A ranking of K episodes as the teacher gives it, and what follows from it.

Positions 0 .. K-1 are the episodes in the order they were shown. An answer is `order` (the
ranked positions, best first) with `groups` (each entry's tie group, 0 = best, consecutive; equal
numbers are equal episodes). A full ranking orders all K; a top-m answer only its best ones, the
rest are unranked (worse than every ranked one, unordered among themselves). `ranks(k)` turns
it into per-position ranks, the form pbrl/models/plackett_luce.py learns from (and that
pbrl/models/rank_math.py's `pair_hits` scores a model's predictions against).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from pbrl.models.rank_math import UNRANKED


@dataclass(kw_only=True)
class RankQuery:
    """K episodes to rank (pbrl/feedback/teacher.py's Query, for K episodes)."""

    task: str
    generation: int
    preference: int  # the query's index over the run
    episodes: list[int]  # global episode indices, in the order shown
    obs: list[np.ndarray]  # each (T_i, obs_dim)
    actions: list[np.ndarray]  # each (T_i, act_dim)
    rewards: list[np.ndarray]  # each (T_i,) float32
    returns: np.ndarray  # (K,) true returns; not for a human's eyes
    top: int | None = None  # rank only the best `top` (None: all)


@dataclass
class RankAnswer:
    label: str  # ranked | skip
    order: tuple[int, ...] = ()
    groups: tuple[int, ...] = ()
    response_s: float = math.nan
    labeler: str = ""

    def ranks(self, k: int) -> np.ndarray:
        """(k,) int64: each position's tie group, UNRANKED where the answer leaves it out."""
        out = np.full(k, UNRANKED, dtype=np.int64)
        out[list(self.order)] = self.groups
        return out


def tie_groups(values: np.ndarray, within: float = 0.0) -> np.ndarray:
    """Values (n,) in the order given -> tie groups (n,) int64: the next value starts a new group
    unless it differs from the one before by no more than `within` (0: only equal values tie)."""
    v = np.asarray(values, dtype=np.float64)
    if v.size == 0:
        return np.zeros(0, dtype=np.int64)
    new = np.abs(np.diff(v)) > within if within > 0 else np.diff(v) != 0
    return np.concatenate([[0], np.cumsum(new)]).astype(np.int64)


def sort_desc(scores: np.ndarray) -> np.ndarray:
    """Positions (K,) by decreasing score; equal scores keep their shown order."""
    return np.argsort(-np.asarray(scores, dtype=np.float64), kind="stable")


def oracle(returns: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The perfect teacher: (order, groups) of all K positions by true return, equal returns tied."""
    order = sort_desc(returns)
    return order, tie_groups(np.asarray(returns, dtype=np.float64)[order])


def cut_top(order: np.ndarray, groups: np.ndarray, top: int | None) -> tuple[np.ndarray, np.ndarray]:
    """Keep the best groups until at least `top` episodes are ranked (a tie at the cut stays whole)."""
    if top is None or top >= len(order):
        return order, groups
    last = groups[top - 1]
    keep = groups <= last
    return order[keep], groups[keep]
