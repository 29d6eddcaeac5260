"""Faults: a killed run resumes to the same log; SIGTERM checkpoints; bad state is an error."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from helpers import compose_run, messages

from pbrl.job.checkpoint import CheckpointError
from pbrl.log.reader import is_complete, scan_log
from pbrl.loop import NonFiniteError, run

ROOT = Path(__file__).resolve().parents[1]
# ~600 Copy Memory generations with the return model: a few seconds, long enough to kill part-way.
ARGS = [
    "task=copy_memory",
    "condition=return_model",
    "budget.episodes=19200",
    "seed=3",
    "checkpoint.every=40",
    "log.progress=false",
]


def _start(job_dir: Path) -> subprocess.Popen:
    cmd = [sys.executable, "-m", "pipelines.train", *ARGS, f"hydra.run.dir={job_dir}"]
    return subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT)


def _wait_for_checkpoint(job_dir: Path, proc: subprocess.Popen, timeout: float = 60.0) -> None:
    deadline = time.time() + timeout
    while not (job_dir / "checkpoint.pt").exists():
        assert proc.poll() is None, proc.stdout.read().decode()
        assert time.time() < deadline, "no checkpoint appeared"
        time.sleep(0.02)
    time.sleep(0.3)  # go on past the checkpoint, so the kill lands mid-way between two


@pytest.fixture(scope="module")
def reference(tmp_path_factory) -> dict:
    """The log of the same run, never interrupted."""
    job = tmp_path_factory.mktemp("reference")
    run(compose_run(ARGS), job)
    return messages(job / "log.mcap")[1]


def _resume_and_compare(job: Path, reference: dict) -> None:
    out = subprocess.run(
        [sys.executable, "-m", "pipelines.train", *ARGS, f"hydra.run.dir={job}"],
        cwd=ROOT,
        capture_output=True,
        text=True,
    )
    assert out.returncode == 0, out.stdout + out.stderr
    text = out.stdout + out.stderr
    assert "resuming from the checkpoint at generation" in text and text.index("resuming from") < text.index(
        "done:"
    )  # said at the start
    scan, resumed = messages(job / "log.mcap")
    assert scan.complete and scan.metadata["pbrl_end"]["status"] == "complete"
    assert resumed == reference  # every message, field by field (timestamps aside)
    assert not (job / "checkpoint.pt").exists() and not (job / "log.resume.mcap").exists()


@pytest.mark.slow
def test_sigkill_then_resume_gives_the_uninterrupted_log(tmp_path, reference):
    job = tmp_path / "job"
    proc = _start(job)
    _wait_for_checkpoint(job, proc)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    killed = scan_log(job / "log.mcap")
    assert not killed.complete and 0 < killed.counts["/generation"] < 600  # a readable prefix survived
    _resume_and_compare(job, reference)


@pytest.mark.slow
def test_sigterm_writes_checkpoint_and_closes_the_log(tmp_path, reference):
    job = tmp_path / "job"
    proc = _start(job)
    _wait_for_checkpoint(job, proc)
    proc.send_signal(signal.SIGTERM)
    assert proc.wait(timeout=30) == 143
    scan = scan_log(job / "log.mcap")
    assert scan.complete and scan.metadata["pbrl_end"]["status"] == "interrupted"  # a finished MCAP file
    assert scan.metadata["pbrl_end"]["reason"] == "SIGTERM"
    assert not is_complete(job / "log.mcap")
    assert (job / "checkpoint.pt").exists()
    _resume_and_compare(job, reference)


@pytest.mark.slow
def test_killed_resume_resumes_again(tmp_path, reference):
    job = tmp_path / "job"
    for _ in range(2):  # kill the first run, then kill its resumption too
        proc = _start(job)
        _wait_for_checkpoint(job, proc)
        time.sleep(0.5)
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    _resume_and_compare(job, reference)


def test_non_finite_loss_stops_with_checkpoint_and_closed_log(tmp_path):
    # Adam's steps are ~lr in size: lr 1e30 sends the weights to infinity within a step or two.
    cfg = compose_run(["train.lr=1e30", "budget.episodes=640"])
    with pytest.raises(NonFiniteError, match=r"generation \d+, round \d+"):
        run(cfg, tmp_path)
    scan = scan_log(tmp_path / "log.mcap")
    assert scan.complete and scan.metadata["pbrl_end"]["status"] == "failed"
    assert "non-finite" in scan.metadata["pbrl_end"]["reason"]
    assert (tmp_path / "checkpoint.pt").exists()


def _interrupted_job(tmp_path: Path) -> Path:
    job = tmp_path / "job"
    proc = _start(job)
    _wait_for_checkpoint(job, proc)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    return job


@pytest.mark.slow
def test_foreign_checkpoint_is_a_clear_error(tmp_path):
    job = _interrupted_job(tmp_path)
    before = (job / "log.mcap").read_bytes()
    with pytest.raises(CheckpointError, match=r"foreign checkpoint.*seed"):
        run(compose_run([a for a in ARGS if not a.startswith("seed")] + ["seed=4"]), job)
    assert (job / "log.mcap").read_bytes() == before  # nothing touched


@pytest.mark.slow
def test_corrupt_checkpoint_is_a_clear_error(tmp_path):
    job = _interrupted_job(tmp_path)
    (job / "checkpoint.pt").write_bytes(b"\x00garbage")
    with pytest.raises(CheckpointError, match="corrupt checkpoint"):
        run(compose_run(ARGS), job)
    assert not os.path.exists(job / "log.resume.mcap")
