"""Graded pairs: the teacher's thresholds, signed grades and the strength-weighted accuracy."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pbrl.config import TeacherConfig
from pbrl.feedback import grades
from pbrl.feedback.teacher import Query, SyntheticTeacher
from pbrl.models import shaped


def _pair(g_a: float, g_b: float) -> Query:
    r = np.zeros(3, np.float32)
    z = np.zeros((3, 1))
    return Query(
        task="copy_memory",
        generation=0,
        preference=0,
        episode_a=0,
        episode_b=1,
        obs_a=z,
        obs_b=z,
        actions_a=z,
        actions_b=z,
        rewards_a=r,
        rewards_b=r,
        return_a=g_a,
        return_b=g_b,
    )


@pytest.mark.parametrize(
    "diff, label, grade",
    [
        (0.0, "tie", 0),
        (0.199, "tie", 0),
        (0.2, "first", 1),
        (0.999, "first", 1),
        (1.0, "first", 2),
        (2.99, "first", 2),
        (3.0, "first", 3),
        (50.0, "first", 3),
        (-0.2, "second", 1),
        (-1.5, "second", 2),
        (-3.0, "second", 3),
        (-0.1, "tie", 0),
    ],
)
def test_oracle_teacher_buckets_the_difference_by_thresholds_times_the_scale(diff, label, grade):
    teacher = SyntheticTeacher(
        TeacherConfig(grades=[0.1, 0.5, 1.5]), 2.0, np.random.default_rng(0)
    )  # s = 2: edges 0.2, 1.0, 3.0
    answer = teacher.answer(_pair(-5.0 + diff, -5.0))
    assert (answer.label, answer.grade) == (label, grade)


def test_fewer_grades_and_names():
    assert grades.names(1) == ("better",) and grades.names(3) == ("slightly better", "better", "much better")
    teacher = SyntheticTeacher(TeacherConfig(grades=[0.0, 1.0]), 1.0, np.random.default_rng(0))
    assert [(a.label, a.grade) for a in (teacher.answer(_pair(d, 0.0)) for d in (0.0, 1e-9, 0.99, 1.0, -2.0))] == [
        ("tie", 0),
        ("first", 1),
        ("first", 1),
        ("first", 2),
        ("second", 2),
    ]


def test_skip_and_stochastic_direction_keep_the_strength_of_the_difference():
    skip = SyntheticTeacher(TeacherConfig(grades=[0.1, 0.5, 1.5], skip_below=-1.0), 1.0, np.random.default_rng(0))
    assert (skip.answer(_pair(-3.0, -2.0)).label, skip.answer(_pair(-3.0, -2.0)).grade) == ("skip", 0)
    noisy = SyntheticTeacher(TeacherConfig(grades=[0.1, 0.5, 1.5], beta=1.0), 1.0, np.random.default_rng(1))
    answers = [noisy.answer(_pair(0.7, 0.0)) for _ in range(4000)]
    assert {a.grade for a in answers} == {2}  # |d| = 0.7 s: "better", whichever way it points
    wrong = np.mean([a.label == "second" for a in answers])
    p = 1 - 1 / (1 + math.exp(-0.7))
    assert abs(wrong - p) < 4 * math.sqrt(p * (1 - p) / 4000)


def test_signed_grades_and_weighted_accuracy():
    assert shaped.signed(np.array([1.0, 0.0, 0.5]), np.array([3, 2, 0])).tolist() == [3, -2, 0]
    correct = np.array([1.0, 0.0, 1.0, np.nan, 0.5])
    g = np.array([3, 1, 1, 2, 2])
    assert grades.weighted_accuracy(correct, g) == pytest.approx((3 + 0 + 1 + 1) / (3 + 1 + 1 + 2))
    assert math.isnan(grades.weighted_accuracy(np.array([1.0]), np.array([0])))
