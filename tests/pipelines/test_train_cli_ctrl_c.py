"""Ctrl-C (SIGINT to the whole process group, as a terminal sends it) during `python -m pipelines.train` exits
130 with one line and no traceback, at any moment (issue 28): while the libraries load, during a run, and in a
joblib sweep, where every swept run ends `interrupted` (joblib used to kill its workers while they stopped,
leaving a log cut without its end record)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from helpers import messages

ROOT = Path(__file__).resolve().parents[2]
RUN = ["condition=return_model", "budget.episodes=6400", "log.progress=false"]
WAIT_S = 600  # a bound on every wait, for a machine shared with other work
EARLY = "interrupted (SIGINT) before the run started: nothing was written"


def _start(*args: str) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "pipelines.train", *args],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        start_new_session=True,  # its own process group, as a terminal's foreground job
    )


def _ctrl_c(proc: subprocess.Popen, when) -> str:
    """SIGINT to the process group once `when()` is true; the whole output."""
    deadline = time.monotonic() + WAIT_S
    while not when():
        assert proc.poll() is None and time.monotonic() < deadline, proc.communicate()[0]
        time.sleep(0.01)
    os.killpg(proc.pid, signal.SIGINT)
    try:
        return proc.communicate(timeout=WAIT_S)[0]
    finally:
        proc.kill()


def _logs(folder: Path) -> list[Path]:
    return sorted(folder.rglob("log.mcap"))


def test_ctrl_c_while_the_libraries_load_is_one_line(tmp_path):
    proc = _start(*RUN, f"hydra.run.dir={tmp_path / 'job'}")
    began = time.monotonic()
    out = _ctrl_c(proc, lambda: time.monotonic() - began > 0.3)  # importing torch
    assert (proc.returncode, out.splitlines()) == (130, [EARLY])
    assert not (tmp_path / "job").exists()


def test_ctrl_c_during_a_run_is_one_line_and_an_interrupted_log(tmp_path):
    job = tmp_path / "job"
    proc = _start(*RUN, f"hydra.run.dir={job}")
    out = _ctrl_c(proc, lambda: bool(_logs(job)))
    lines = out.splitlines()
    assert proc.returncode == 130 and len(lines) == 1 and "Traceback" not in out, out
    assert (
        lines[0].endswith("checkpoint of its start written, run again to resume") and "SIGINT in generation" in lines[0]
    )
    assert messages(job / "log.mcap")[0].metadata["pbrl_end"]["status"] == "interrupted"


@pytest.mark.slow
def test_ctrl_c_in_a_joblib_sweep_marks_every_run_interrupted(tmp_path):
    pytest.importorskip("hydra_plugins.hydra_joblib_launcher")
    sweep = tmp_path / "sweep"
    proc = _start(
        "-m", "hydra/launcher=pbrl_joblib", "hydra.launcher.n_jobs=2", "seed=0,1", *RUN, f"hydra.sweep.dir={sweep}"
    )
    out = _ctrl_c(proc, lambda: len(_logs(sweep)) == 2)
    assert proc.returncode == 130 and "Traceback" not in out, out
    assert (
        out.splitlines()[-1] == "interrupted (SIGINT): the sweep's jobs stopped at a checkpoint; run it again to resume"
    )
    ends = [messages(log)[0].metadata.get("pbrl_end") for log in _logs(sweep)]
    assert [(e or {}).get("status") for e in ends] == ["interrupted", "interrupted"], ends
    assert [e["reason"] for e in ends] == ["SIGINT", "SIGINT"]
