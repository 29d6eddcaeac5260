"""The synthetic teacher: each B-Pref knob against hand computation; label rates within binomial bounds."""

from __future__ import annotations

import math

import numpy as np
import pytest
from helpers import compose_run

from pbrl.config import TeacherConfig
from pbrl.feedback import teacher as teachers
from pbrl.feedback.teachers import make


def _teacher(seed=0, scale=1.0, **knobs):
    return teachers.SyntheticTeacher(TeacherConfig(**knobs), scale, np.random.default_rng(seed))


def test_oracle_labels_and_perfect_teacher():
    assert teachers.oracle_labels(np.array([1.0, -2.0, 0.5]), np.array([0.0, 3.0, 0.5])) == ["first", "second", "tie"]
    assert _teacher().labels(np.array([1.0, -2.0, 0.5]), np.array([0.0, 3.0, 0.5])) == ["first", "second", "tie"]


def test_myopic_return_by_hand():
    r = np.array([[1.0, 0.0, 2.0], [0.0, 0.0, 0.0]], dtype=np.float32)
    g = teachers.judged_returns(r, np.array([3.0, 0.0]), 0.5)
    np.testing.assert_allclose(g, [1 * 0.25 + 0 * 0.5 + 2 * 1, 0.0])  # gamma^(T-t): the last step weighs 1
    assert teachers.judged_returns(r, np.array([3.0, 0.0]), 1.0).tolist() == [3.0, 0.0]  # gamma 1: the true returns
    # the end decides: a is better over the whole episode, b at the end
    ra, rb = np.array([5.0, 5.0, 0.0]), np.array([0.0, 0.0, 1.0])
    q = teachers.Query(
        task="copy_memory",
        generation=0,
        preference=0,
        episode_a=0,
        episode_b=1,
        obs_a=None,
        obs_b=None,
        actions_a=None,
        actions_b=None,
        rewards_a=ra,
        rewards_b=rb,
        return_a=10.0,
        return_b=1.0,
    )
    assert _teacher(gamma=0.1).answer(q).label == "second" and _teacher().answer(q).label == "first"


def test_skip_equal_and_order_of_the_knobs():
    t = _teacher(scale=2.0, skip_below=-1.0, eps_equal=0.5)
    # max(G) < -1: skip (before anything else); |diff| < 0.5 * 2 = 1: tie; else the oracle
    assert t.labels(np.array([-3.0, 0.0, 0.0, 5.0]), np.array([-2.0, 0.9, -1.0, -5.0])) == [
        "skip",
        "tie",
        "first",
        "first",
    ]
    # a mistake is applied before equal: a flipped near pair is still a tie; a tie is never flipped
    t = _teacher(eps_mistake=1.0, eps_equal=0.1)
    assert t.labels(np.array([0.0, 1.0, 2.0]), np.array([0.05, 0.0, 2.0])) == ["tie", "second", "tie"]


def test_answer_is_synthetic_and_a_context_manager():
    cfg = compose_run([])
    with make(cfg, np.random.default_rng(0)) as t:
        q = teachers.Query(
            task="copy_memory",
            generation=3,
            preference=7,
            episode_a=10,
            episode_b=11,
            obs_a=np.zeros((7, 1)),
            obs_b=np.zeros((7, 1)),
            actions_a=np.zeros((7, 1)),
            actions_b=np.zeros((7, 1)),
            rewards_a=np.zeros(7, np.float32),
            rewards_b=np.ones(7, np.float32),
            return_a=0.0,
            return_b=7.0,
        )
        a = t.answer(q)
    assert t.source == "synthetic" and a.label == "second" and math.isnan(a.response_s) and a.labeler == ""


def _binomial_ok(k: int, n: int, p: float, z: float = 4.5) -> bool:
    return abs(k - n * p) <= z * math.sqrt(n * p * (1 - p))


@pytest.mark.parametrize("eps", [0.1, 0.25])
def test_mistake_rate_within_binomial_bounds(eps):
    n = 4000
    rng = np.random.default_rng(1)
    g_a, g_b = rng.normal(size=n), rng.normal(size=n)
    labels = _teacher(seed=2, eps_mistake=eps).labels(g_a, g_b)
    wrong = sum(label != o for label, o in zip(labels, teachers.oracle_labels(g_a, g_b)))
    assert _binomial_ok(wrong, n, eps)


def test_stochastic_rate_matches_the_logistic_formula():
    n, beta, s = 4000, 2.0, 3.0
    for diff in (0.5, 3.0, -1.5):  # P(first) = 1 / (1 + exp(-beta diff / s))
        labels = _teacher(seed=int(diff * 10) + 50, scale=s, beta=beta).labels(np.full(n, diff), np.zeros(n))
        p = 1 / (1 + math.exp(-beta * diff / s))
        assert _binomial_ok(labels.count("first"), n, p) and labels.count("tie") == 0


def test_same_stream_same_labels():
    g_a, g_b = np.random.default_rng(0).normal(size=(2, 100))
    a = _teacher(seed=9, beta=1.0, eps_mistake=0.2).labels(g_a, g_b)
    assert a == _teacher(seed=9, beta=1.0, eps_mistake=0.2).labels(g_a, g_b)
    assert a != _teacher(seed=10, beta=1.0, eps_mistake=0.2).labels(g_a, g_b)


@pytest.mark.slow
def test_human_teacher_is_the_hooked_module(monkeypatch):
    import sys
    import types

    fake = types.ModuleType("pbrl.feedback.human")
    fake.make = lambda cfg: ("human teacher for", cfg.task.name)
    monkeypatch.setitem(sys.modules, "pbrl.feedback.human", fake)
    assert make(compose_run(["teacher=human"]), np.random.default_rng(0)) == (
        "human teacher for",
        "copy_memory",
    )
