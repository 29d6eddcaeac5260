"""The issue-9 grids (+experiment=noise, +experiment=active), composed without running, and each
job's config valid."""

from __future__ import annotations

import itertools

import pytest
from helpers import compose_run
from test_sweeps import sweep_grid

from pbrl.config import validate

pytestmark = pytest.mark.slow  # composes every job of two sweeps

TEACHERS = ["oracle", "mistake", "mistake25", "stochastic", "myopic", "equal"]


def test_noise_grid_is_every_teacher_preset_times_4_seeds():
    sweep_dir, params, jobs = sweep_grid(["+experiment=noise", "task=copy_memory"])
    assert sweep_dir == "multirun/noise"
    assert set(jobs) == set(itertools.product(TEACHERS, ["0", "1", "2", "3"]))
    for teacher in TEACHERS:
        cfg = validate(compose_run(["+experiment=noise", f"teacher={teacher}"]))
        assert cfg.condition.name == "return_model" and cfg.teacher.name == teacher.replace("25", "")
    assert compose_run(["teacher=mistake25"]).teacher.eps_mistake == 0.25


def test_active_grid_is_queries_times_schedules_with_an_ensemble():
    sweep_dir, _, jobs = sweep_grid(["+experiment=active", "task=pendulum_xy"])
    assert sweep_dir == "multirun/active"
    assert set(jobs) == set(
        itertools.product(
            ["uniform", "disagreement", "entropy"],
            ["early_stopping", "fixed_rate", "fixed_rate_half"],
            map(str, range(4)),
        )
    )
    for q, s in itertools.product(["uniform", "entropy"], ["early_stopping", "fixed_rate_half"]):
        cfg = validate(compose_run(["+experiment=active", f"query={q}", f"schedule={s}"]))
        assert cfg.model.ensemble == 3 and cfg.query.name == q
    assert compose_run(["schedule=fixed_rate_half"]).schedule.episodes_per_preference == 28.0
