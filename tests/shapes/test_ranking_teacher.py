"""The synthetic teacher's rankings: Gumbel noise draws Plackett-Luce (frequencies within sampling
bounds of the formula), and B-Pref's other knobs on K episodes."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from pbrl.config import TeacherConfig
from pbrl.feedback.rank_teacher import order_and_groups
from pbrl.feedback.ranking import RankAnswer, RankQuery, cut_top, oracle, tie_groups
from pbrl.feedback.teacher import SyntheticTeacher

CHI2_999_DF23 = 49.728  # the chi-square distribution's 0.999 quantile for 23 degrees of freedom (tables)


def _query(returns, top=None, steps=3) -> RankQuery:
    k = len(returns)
    rewards = [np.full(steps, r / steps, dtype=np.float32) for r in returns]
    z = [np.zeros((steps, 1))] * k
    return RankQuery(
        task="copy_memory",
        generation=0,
        preference=0,
        episodes=list(range(k)),
        obs=z,
        actions=z,
        rewards=rewards,
        returns=np.array(returns, dtype=np.float64),
        top=top,
    )


def rank(cfg: TeacherConfig, scale: float, rng: np.random.Generator, query: RankQuery) -> RankAnswer:
    """The synthetic teacher's ranking (its judged returns, then pbrl.feedback.rank_teacher.rank)."""
    return SyntheticTeacher(cfg, scale, rng).rank(query)


def _pl_probability(w: np.ndarray, order: tuple[int, ...]) -> float:
    """Plackett-Luce by its definition: each place's chosen weight over the weights still in play."""
    left, p = list(range(len(w))), 1.0
    for i in order:
        p *= w[i] / sum(w[j] for j in left)
        left.remove(i)
    return p


@pytest.mark.slow
def test_gumbel_rankings_follow_plackett_luce():
    g, beta, scale, n = np.array([0.5, 0.0, -0.3, -1.0]), 1.5, 0.5, 60_000
    cfg = TeacherConfig(beta=beta)
    rng = np.random.default_rng(12)
    counts: dict[tuple, int] = {}
    for _ in range(n):
        order, groups = order_and_groups(cfg, scale, g, rng)
        assert groups.tolist() == [0, 1, 2, 3]
        counts[tuple(order.tolist())] = counts.get(tuple(order.tolist()), 0) + 1
    w = np.exp(beta * g / scale)
    chi2 = 0.0
    for perm in itertools.permutations(range(4)):
        p = _pl_probability(w, perm)
        f = counts.get(perm, 0)
        chi2 += (f - n * p) ** 2 / (n * p)
        assert abs(f / n - p) <= 4.5 * math.sqrt(p * (1 - p) / n), perm  # each ranking: a binomial bound
    assert chi2 < CHI2_999_DF23


def test_k2_is_the_pair_teachers_sigmoid():
    cfg, n = TeacherConfig(beta=2.0), 20_000
    rng = np.random.default_rng(3)
    first = sum(order_and_groups(cfg, 1.0, np.array([0.4, 0.0]), rng)[0][0] == 0 for _ in range(n)) / n
    p = 1 / (1 + math.exp(-2.0 * 0.4))
    assert abs(first - p) < 4 * math.sqrt(p * (1 - p) / n)


def test_perfect_teacher_orders_by_return_with_equal_returns_tied():
    answer = rank(TeacherConfig(), 1.0, np.random.default_rng(0), _query([-1.0, 2.0, -1.0, 0.5]))
    assert answer.label == "ranked" and answer.order == (1, 3, 0, 2) and answer.groups == (0, 1, 2, 2)
    assert answer.ranks(4).tolist() == [2, 0, 2, 1]
    order, groups = oracle(np.array([-1.0, 2.0, -1.0, 0.5]))
    assert order.tolist() == [1, 3, 0, 2] and groups.tolist() == [0, 1, 2, 2]


def test_eps_equal_chains_neighbours_and_top_m_keeps_whole_groups():
    cfg = TeacherConfig(eps_equal=0.15)  # within 0.15 s of the one before: tied
    answer = rank(
        cfg, 2.0, np.random.default_rng(0), _query([0.0, 0.25, 0.5, 2.0, 1.9])
    )  # 2.0, 1.9 | 0.5, 0.25, 0.0 chained
    assert answer.order == (3, 4, 2, 1, 0) and answer.groups == (0, 0, 1, 1, 1)
    top = rank(TeacherConfig(), 1.0, np.random.default_rng(0), _query([3.0, 1.0, 3.0, 0.0], top=1))
    assert top.order == (0, 2) and top.groups == (0, 0)  # the tie at the cut stays whole
    assert top.ranks(4).tolist()[1] == top.ranks(4).tolist()[3] > 1  # both unranked
    o, gr = cut_top(np.array([2, 0, 1, 3]), np.array([0, 1, 2, 3]), 2)
    assert o.tolist() == [2, 0] and gr.tolist() == [0, 1]


def test_skip_gamma_and_mistakes():
    assert (
        rank(TeacherConfig(skip_below=0.0), 1.0, np.random.default_rng(0), _query([-1.0, -0.5, -2.0])).label == "skip"
    )
    assert (
        rank(TeacherConfig(skip_below=0.0), 1.0, np.random.default_rng(0), _query([-1.0, 0.5, -2.0])).label == "ranked"
    )
    q = _query([0.0, 0.0, 0.0], steps=2)
    q.rewards = [np.array([1.0, 0.0], np.float32), np.array([0.0, 1.0], np.float32), np.array([0.5, 0.5], np.float32)]
    q.returns = np.array([1.0, 1.0, 1.0])
    assert rank(TeacherConfig(gamma=0.5), 1.0, np.random.default_rng(0), q).order == (
        1,
        2,
        0,
    )  # the last step weighs most
    cfg, n = TeacherConfig(eps_mistake=0.3), 6000
    rng = np.random.default_rng(5)
    seen = {}
    for _ in range(n):
        a = rank(cfg, 1.0, rng, _query([3.0, 2.0, 1.0, 0.0]))
        seen[a.order] = seen.get(a.order, 0) + 1
    assert set(seen) == {(0, 1, 2, 3), (1, 0, 2, 3), (0, 2, 1, 3), (0, 1, 3, 2)}  # one neighbouring swap at most
    assert abs(seen[(0, 1, 2, 3)] / n - 0.7) < 4 * math.sqrt(0.21 / n)
    for swapped in ((1, 0, 2, 3), (0, 2, 1, 3), (0, 1, 3, 2)):
        assert abs(seen[swapped] / n - 0.1) < 4 * math.sqrt(0.09 / n)
    tied = rank(TeacherConfig(eps_mistake=1.0), 1.0, np.random.default_rng(0), _query([1.0, 1.0, 0.0]))
    assert tied.order == (2, 0, 1) and tied.groups == (0, 1, 1)  # groups swap whole; the tie stays a tie


def test_tie_groups():
    assert tie_groups(np.array([3.0, 3.0, 2.0, 1.0, 1.0])).tolist() == [0, 0, 1, 2, 2]
    assert tie_groups(np.array([3.0, 2.9, 2.0]), within=0.2).tolist() == [0, 0, 1]
