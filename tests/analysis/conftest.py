"""Shared tiny logs for the analysis tests: made once per session (about 3 s)."""

from __future__ import annotations

from pathlib import Path

import pytest
from helpers import compose_run

from pbrl.loop import run

# (task, condition, seed, training episodes): every condition of both tasks, two seeds where the
# metrics aggregate over runs; Copy Memory runs of different lengths to exercise alignment.
RUNS = [
    ("copy_memory", "return_model", 1, 640),
    ("copy_memory", "return_model", 2, 480),
    ("copy_memory", "reward_model", 1, 640),
    ("copy_memory", "reward_model", 2, 640),
    ("copy_memory", "true_return", 1, 640),
    ("copy_memory", "no_memory", 1, 640),
    ("pendulum_xy", "return_model", 1, 160),
    ("pendulum_xy", "reward_model", 1, 160),
    ("pendulum_xy", "true_return", 1, 160),
]


@pytest.fixture(scope="session")
def run_specs() -> list[tuple[str, str, int, int]]:
    """RUNS: (task, condition, seed, training episodes) of each log in `runs_dir`."""
    return list(RUNS)


@pytest.fixture(scope="session")
def runs_dir(tmp_path_factory) -> Path:
    """A folder of complete logs: <task>/<condition>/seed<seed>/log.mcap for each of RUNS."""
    root = tmp_path_factory.mktemp("analysis_runs")
    for task, condition, seed, episodes in RUNS:
        cfg = compose_run([f"task={task}", f"condition={condition}", f"budget.episodes={episodes}", f"seed={seed}"])
        run(cfg, root / task / condition / f"seed{seed}")
    return root
