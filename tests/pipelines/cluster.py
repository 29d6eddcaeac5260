"""Helpers for the tests against real clusters (test_slurm_cluster.py, test_ray_cluster.py): sweeps
started in the background, every wait bounded, and plain runs to compare the sweeps' logs with."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

from helpers import compose_run, messages

from pbrl.log.reader import LogError, scan_log
from pbrl.loop import run

ROOT = Path(__file__).resolve().parents[2]
# 400 Copy Memory generations with the return model: long enough to be stopped part-way on a busy
# machine, with checkpoints to resume from.
JOB = [
    "task=copy_memory",
    "condition=return_model",
    "budget.episodes=12800",
    "checkpoint.every=50",
    "log.progress=false",
]


def wait_for(what: str, ready: Callable[[], bool], timeout: float, poll: float = 0.5) -> None:
    """Poll `ready` until it holds; fail naming `what` after `timeout` seconds."""
    deadline = time.monotonic() + timeout
    while not ready():
        assert time.monotonic() < deadline, f"{what}: not within {timeout:.0f} s"
        time.sleep(poll)


class Sweep:
    """`python -m pipelines.train -m <args>` in the background, in its own process group."""

    def __init__(self, args: list[str], out: Path, env: dict | None = None):
        self.out = out
        self._file = out.open("w")
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "pipelines.train", "-m", *args],
            cwd=ROOT,
            stdout=self._file,
            stderr=subprocess.STDOUT,
            start_new_session=True,
            env={**os.environ, **(env or {})},
        )

    def running(self) -> bool:
        return self.proc.poll() is None

    def wait(self, timeout: float) -> int:
        try:
            return self.proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            self.stop()
            raise AssertionError(f"the sweep did not end within {timeout:.0f} s:\n{self.text()[-3000:]}") from None

    def stop(self) -> None:
        """End the sweep and whatever it started locally (its process group), TERM then KILL."""
        for sig, grace in ((signal.SIGTERM, 30), (signal.SIGKILL, 30)):
            if self.proc.poll() is not None:
                break
            try:
                os.killpg(self.proc.pid, sig)
            except ProcessLookupError:
                break
            try:
                self.proc.wait(timeout=grace)
            except subprocess.TimeoutExpired:
                pass
        self._file.close()

    def text(self) -> str:
        if not self._file.closed:  # stop() closes it
            self._file.flush()
        return self.out.read_text(errors="replace")


def plain_logs(folder: Path, seeds: list[int], job: list[str] = JOB) -> dict[int, dict]:
    """The logs of plain runs (no launcher) of `job` for each seed: the sweeps must equal them."""
    out = {}
    for seed in seeds:
        run(compose_run([*job, f"seed={seed}"]), folder / f"seed{seed}")
        out[seed] = messages(folder / f"seed{seed}" / "log.mcap")[1]
    return out


def job_dir(sweep: Path, seed: int) -> Path:
    return sweep / "copy_memory" / "return_model" / f"seed{seed}"


def end_status(job: Path) -> tuple[str, str]:
    """(status, reason) of a job's log end record; ("", "") while it has none (or no log yet)."""
    try:
        end = scan_log(job / "log.mcap").metadata.get("pbrl_end", {})
    except (OSError, LogError):
        return "", ""
    return end.get("status", ""), end.get("reason", "")


def same_as_plain(sweep: Path, plain: dict[int, dict]) -> None:
    for seed, reference in plain.items():
        scan, log = messages(job_dir(sweep, seed) / "log.mcap")
        assert scan.complete, f"seed {seed}: not complete"
        assert log == reference, f"seed {seed}: the sweep's log differs from the plain run's"
