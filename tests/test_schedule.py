"""Query schedules: early stopping's streak (with uniform probes for hard queries), fixed rate, anneal."""

from __future__ import annotations

import math

import numpy as np
from helpers import compose_run

from pbrl.config import owed
from pbrl.feedback import query, schedule


def _ask(cfg, hits, preferences=0, episodes=32):
    """Drive a Plan with a scripted sequence of fresh-prediction outcomes; (asked, probes, plan)."""
    plan = schedule.Plan(cfg, preferences, episodes)
    probes, k = [], 0
    while plan.more():
        probe = plan.probe()
        probes.append(probe)
        plan.record(hits[k], probe)
        k += 1
    return k, probes, plan


def test_early_stopping_needs_patience_correct_in_a_row():
    cfg = compose_run([])
    assert _ask(cfg, [1.0] * 20)[0] == 2  # a perfect model costs exactly `patience`
    asked, probes, plan = _ask(cfg, [1.0, 0.0, 1.0, math.nan, 1.0, 1.0] + [0.0] * 20)  # a miss or a tie restarts
    assert asked == 6 and all(probes) and plan.decision == "patience" and plan.streak == 2
    asked, _, plan = _ask(cfg, [0.0] * 20)
    assert asked == 16 and plan.decision == "max_per_generation"


def test_hard_queries_alternate_with_uniform_probes_and_only_probes_count():
    cfg = compose_run(["query=disagreement", "model.ensemble=2"])
    # probe hit, selected miss (ignored), probe hit -> stop after 3 asks
    asked, probes, plan = _ask(cfg, [1.0, 0.0, 1.0, 0.0])
    assert asked == 3 and probes == [True, False, True] and plan.decision == "patience"
    # a selected pair that the model gets right does not shorten the round
    asked, probes, _ = _ask(cfg, [0.0, 1.0, 1.0, 1.0, 1.0, 1.0])
    assert asked == 5 and probes == [True, False, True, False, True]


def test_fixed_rate_is_floor_of_episodes_over_rate():
    cfg = compose_run(["schedule=fixed_rate", "schedule.episodes_per_preference=13"])
    asked = [0]
    for g in range(1, 8):  # 32 episodes a generation: floor(32 g / 13) in all after generation g
        n, probes, plan = _ask(cfg, [1.0] * 99, preferences=sum(asked), episodes=32 * g)
        assert not any(probes) and plan.decision == "fixed_rate"
        asked.append(n)
    assert np.cumsum(asked).tolist() == [0, 2, 4, 7, 9, 12, 14, 17]


def test_anneal_is_rl_teachers_label_annealer():
    cfg = compose_run(["schedule=anneal", "schedule.total=300", "schedule.pretrain=30", "budget.episodes=3200"])
    # hand computation: L (p + (1 - p)(1 - 0.01^(E / E_max))), L = 300, p = 0.1
    assert owed(cfg, 0) == 30
    assert owed(cfg, 1600) == math.floor(300 * (0.1 + 0.9 * (1 - 0.1)))  # 0.01^0.5 = 0.1 -> 273
    assert owed(cfg, 3200) == math.floor(300 * (0.1 + 0.9 * 0.99))  # 297
    assert _ask(cfg, [1.0] * 99, preferences=0, episodes=32)[0] == owed(cfg, 32)


def test_uniform_pair_is_uniform_over_distinct_ordered_pairs():
    rng = np.random.default_rng(0)
    counts = np.zeros((4, 4))
    for _ in range(12_000):
        counts[query.uniform_pair(rng, 4)] += 1
    assert np.all(np.diag(counts) == 0)
    off = counts[~np.eye(4, dtype=bool)]
    assert off.min() > 0.8 * off.mean()
