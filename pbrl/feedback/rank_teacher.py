"""The synthetic teacher's answer to a ranking of K episodes, with B-Pref's knobs (pbrl/feedback/teacher.py's
order of them; for K = 2 each step is the pair teacher's):

  1. gamma: it judges G_i = sum_t gamma^(T_i - t) r_t of each episode;
  2. skip_below: if max_i G_i < skip_below, the answer is skip;
  3. beta: inf, the order of G (equal G tied); finite, the order of beta G_i / s + Gumbel noise,
     which draws exactly from Plackett-Luce with weights exp(beta G_i / s) (the Gumbel-max trick,
     applied to all places at once; for K = 2: P(a first) = sigmoid(beta (G_a - G_b) / s));
  4. eps_mistake: with this probability two neighbouring tie groups, drawn uniformly, swap places
     (for K = 2: the pair's flip; a tie stays a tie);
  5. eps_equal: in the answered order, an episode ties with the one before it when their G differ
     by less than eps_equal * s (chained: single linkage along the order);
  6. query.top = m: only the best groups covering at least m episodes are given.
s = the run's return scale. Its randomness comes from the run's "teacher" stream only.
"""

from __future__ import annotations

import math

import numpy as np

from pbrl.config import TeacherConfig
from pbrl.feedback.ranking import RankAnswer, cut_top, sort_desc, tie_groups


def order_and_groups(
    cfg: TeacherConfig, scale: float, g: np.ndarray, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray]:
    """Steps 3 to 5 for judged returns g (K,): (order, groups) of all K positions."""
    if math.isinf(cfg.beta):
        order = sort_desc(g)
        groups = tie_groups(g[order])
    else:
        order = sort_desc(cfg.beta * g / scale + rng.gumbel(size=g.shape[0]))
        groups = np.arange(g.shape[0], dtype=np.int64)
    if cfg.eps_mistake > 0 and rng.random() < cfg.eps_mistake and groups[-1] > 0:
        order, groups = _swap_neighbours(order, groups, int(rng.integers(groups[-1])))
    if cfg.eps_equal > 0:
        within = np.abs(np.diff(g[order])) < cfg.eps_equal * scale
        groups = np.concatenate([[0], np.cumsum((np.diff(groups) > 0) & ~within)]).astype(np.int64)
    return order, groups


def _swap_neighbours(order: np.ndarray, groups: np.ndarray, first: int) -> tuple[np.ndarray, np.ndarray]:
    """Groups `first` and `first + 1` trade places (each keeps its members' order)."""
    a, b = groups == first, groups == first + 1
    before, after = groups < first, groups > first + 1
    order = np.concatenate([order[before], order[b], order[a], order[after]])
    groups = np.concatenate([groups[before], np.full(b.sum(), first), np.full(a.sum(), first + 1), groups[after]])
    return order, groups.astype(np.int64)


def rank(cfg: TeacherConfig, scale: float, rng: np.random.Generator, g: np.ndarray, top: int | None) -> RankAnswer:
    """The synthetic teacher's answer to one ranking query, given its judged returns g (K,) (step 1,
    `pbrl.feedback.teacher.judged_returns`) and query.top: steps 2 to 6 (module docstring)."""
    if cfg.skip_below is not None and g.max() < cfg.skip_below:
        return RankAnswer("skip")
    order, groups = cut_top(*order_and_groups(cfg, scale, g, rng), top)
    return RankAnswer("ranked", tuple(int(i) for i in order), tuple(int(x) for x in groups))
