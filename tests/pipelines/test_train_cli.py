"""`python -m pipelines.train` as a user runs it."""

import subprocess
import sys
from pathlib import Path

import pytest

from pbrl.log.reader import is_complete, read_metadata

ROOT = Path(__file__).resolve().parents[2]


def _train(*args):
    return subprocess.run([sys.executable, "-m", "pipelines.train", *args], cwd=ROOT, capture_output=True, text=True)


@pytest.mark.slow
def test_writes_log_beside_hydra_dir_and_skips_a_complete_one(tmp_path):
    job = tmp_path / "job"
    args = ["task=pendulum_xy", "condition=return_model", "seed=3", "budget.episodes=64", f"hydra.run.dir={job}"]
    out = _train(*args)
    assert out.returncode == 0, out.stderr
    assert (job / ".hydra" / "config.yaml").exists() and is_complete(job / "log.mcap")
    meta = read_metadata(job / "log.mcap")
    assert (meta["task"], meta["condition"], meta["seed"], meta["model_params"]) == (
        "pendulum_xy",
        "return_model",
        "3",
        "5497",
    )
    before = (job / "log.mcap").stat().st_mtime_ns
    again = _train(*args)
    assert again.returncode == 0 and "skipped" in again.stdout + again.stderr
    assert (job / "log.mcap").stat().st_mtime_ns == before


@pytest.mark.slow
def test_bad_input_names_the_key_and_computes_nothing(tmp_path):
    out = _train("task=cartpole", f"hydra.run.dir={tmp_path / 'a'}")
    assert (out.returncode, out.stderr) == (  # the nearest option (issue 28)
        2,
        "error: invalid config: task=cartpole: no such option in conf/task/; did you mean task=cartpole_positions?\n",
    )
    out = _train("task.sigma=-1", f"hydra.run.dir={tmp_path / 'b'}")
    assert out.returncode == 2 and "task.sigma" in out.stdout + out.stderr
    assert not (tmp_path / "b" / "log.mcap").exists()


@pytest.mark.slow
def test_task_gym_without_env_id_is_one_line_naming_the_key(tmp_path):
    out = _train("task=gym", f"hydra.run.dir={tmp_path / 'job'}")
    lines = [line for line in out.stderr.splitlines() if line.strip()]
    assert out.returncode == 2 and lines == [
        "error: invalid config: task.env_id is required for task=gym (task.env_id=ID, any registered gymnasium id)"
    ], out.stdout + out.stderr
    assert not (tmp_path / "job" / "log.mcap").exists()
