"""Re-running a sweep resumes it: complete jobs are skipped untouched, incomplete ones run again
with their partial log kept aside in the job dir (pbrl.job.directory)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
from helpers import messages

from pbrl.log.reader import is_complete

pytestmark = pytest.mark.slow  # sweeps run twice

ROOT = Path(__file__).resolve().parents[2]


def train(*args: str, check: bool = True) -> subprocess.CompletedProcess:
    cmd = [sys.executable, "-m", "pipelines.train", *args]
    out = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0 or not check, (
        f"{' '.join(cmd)} exited {out.returncode}\n{out.stdout[-3000:]}\n{out.stderr[-3000:]}"
    )
    return out


def test_second_run_skips_complete_jobs_and_reruns_a_truncated_one(tmp_path):
    sweep = tmp_path / "sweep"
    args = [
        "-m",
        "+experiment=quick",
        "task=copy_memory",
        "condition=return_model,true_return",
        "seed=0",
        "budget.episodes=64",
        "log.progress=false",
        f"hydra.sweep.dir={sweep}",
    ]
    train(*args)
    done = sweep / "copy_memory/true_return/seed0/log.mcap"
    cut = sweep / "copy_memory/return_model/seed0/log.mcap"
    assert is_complete(done) and is_complete(cut)
    done_bytes, done_mtime = done.read_bytes(), done.stat().st_mtime_ns
    original = tmp_path / "original.mcap"
    original.write_bytes(cut.read_bytes())
    truncated = original.read_bytes()[: original.stat().st_size // 2]
    cut.write_bytes(truncated)  # as if the run had been killed half way
    assert not is_complete(cut)

    out = train(*args)

    assert "skipped" in out.stdout and str(done) in out.stdout
    assert done.read_bytes() == done_bytes and done.stat().st_mtime_ns == done_mtime  # not rewritten
    assert is_complete(cut)  # re-run in full ...
    assert messages(cut)[1] == messages(original)[1]  # ... to the same log as the first time
    kept = [p for p in cut.parent.iterdir() if p.is_file() and p.read_bytes() == truncated]
    assert len(kept) == 1 and kept[0].name != "log.mcap", "the incomplete log must be kept under a new name"
    assert kept[0].suffix == ".mcap"


def test_a_complete_log_of_another_config_is_an_error_and_the_sweep_goes_on(tmp_path):
    """The sweep dir is fixed, so a job dir can meet a command with another budget: skipping would
    pass the old run off as this one. The job fails, naming the key; the sweep's other jobs run."""
    sweep = tmp_path / "sweep"
    args = ["-m", "task=copy_memory", "condition=true_return", "log.progress=false", f"hydra.sweep.dir={sweep}"]
    train(*args, "seed=0", "budget.episodes=32")
    log = sweep / "copy_memory/true_return/seed0/log.mcap"
    before = log.read_bytes()
    out = train(*args, "seed=0,1", "budget.episodes=64", check=False)
    assert out.returncode != 0
    assert "budget.episodes" in out.stdout + out.stderr
    assert log.read_bytes() == before
    assert is_complete(sweep / "copy_memory/true_return/seed1/log.mcap")  # seed 1 ran after seed 0 failed
