"""A SIGTERM at the very start of a run is honoured within the 3 s the issue allows (issue 28): the first
optimiser build imports torch._dynamo (seconds), which the job now imports before its stop handlers, so
no stop request waits for it. A ranking run (query.k=4) is the case the issue measured."""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from pathlib import Path

from helpers import messages

ROOT = Path(__file__).resolve().parents[1]
BOUND_S = 3.0  # the bound on a stop request, from the signal to the process's exit
WAIT_S = 600  # a bound on every other wait, for a machine shared with other work


def _started(job: Path, proc: subprocess.Popen) -> None:
    """Wait until the run holds its job directory's lock (its stop handlers are installed before it)."""
    deadline = time.monotonic() + WAIT_S
    while not (job / ".pbrl.lock").exists():
        assert proc.poll() is None and time.monotonic() < deadline, proc.stdout.read() if proc.stdout else ""
        time.sleep(0.002)


def test_sigterm_at_the_start_of_a_ranking_run_stops_within_3_s(tmp_path):
    job = tmp_path / "job"
    args = ["query.k=4", "budget.episodes=320", "log.progress=false", f"hydra.run.dir={job}"]
    began = time.monotonic()
    proc = subprocess.Popen(
        [sys.executable, "-m", "pipelines.train", *args],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    try:
        _started(job, proc)
        sent = time.monotonic()
        proc.send_signal(signal.SIGTERM)
        out, _ = proc.communicate(timeout=WAIT_S)
        took = time.monotonic() - sent
    finally:
        proc.kill()
    where = f"the run started {sent - began:.2f} s before the signal; output: {out!r}"
    assert proc.returncode == 143, where
    assert took < BOUND_S, f"SIGTERM took {took:.2f} s to stop the run; {where}"
    assert "Traceback" not in out and len(out.splitlines()) == 1, where
    end = messages(job / "log.mcap")[0].metadata["pbrl_end"]
    assert (end["status"], end["reason"], end["generations"]) == ("interrupted", "SIGTERM", "0")
