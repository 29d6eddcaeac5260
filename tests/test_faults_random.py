"""Randomised fault injection: a short run and its resumes are killed (SIGKILL) or stopped (SIGTERM)
again and again at random moments and at planted points (start-up, the lock, the copy of the old
log, checkpoint writes, the final rename); one plain re-run then gives the log of an uninterrupted
run, message for message. Two processes on one directory: the second exits 2 and touches nothing.

Runs are real `pipelines.train` processes forked from tests/fault_server.py (start-up in
milliseconds), plus a few cold `python -m pipelines.train` starts killed during their imports.
"""

from __future__ import annotations

import collections
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from fault_server import reference_run, serving
from helpers import messages

pytestmark = pytest.mark.slow  # kill campaigns: dozens of runs killed and resumed

ROOT = Path(__file__).resolve().parents[1]
# 20 Copy Memory generations with the return model, a checkpoint (and artifacts) after each: about a second.
ARGS = [
    "task=copy_memory",
    "condition=return_model",
    "budget.episodes=640",
    "seed=5",
    "checkpoint.every=1",
    "log.progress=false",
]
LEFTOVERS = ("checkpoint.pt", "checkpoint.pt.tmp", "log.resume.mcap", "log.resume.prev.mcap")
TIME_BOUND_S = 240  # per campaign: a hang or a far too slow machine fails it; no timing is asserted otherwise


@pytest.fixture(scope="module")
def server():
    with serving(ARGS) as s:
        yield s


@pytest.fixture(scope="module")
def reference(server, tmp_path_factory) -> tuple[dict, float]:
    """The uninterrupted run's messages, and how long a whole run takes here."""
    start = time.monotonic()
    log = reference_run(server, tmp_path_factory.mktemp("reference"))
    return messages(log)[1], time.monotonic() - start


def _plan(rng: np.random.Generator, sig: str) -> dict | None:
    """None (a signal at a random moment) half of the time, else a planted point."""
    kind = rng.choice(["time", "time", "time", "time", "copy", "checkpoint", "commit", "lock"])
    if kind == "time":
        return None
    plan = {"at": str(kind), "signal": sig}
    if kind == "copy":
        plan["after"] = int(rng.integers(0, 400))
    elif kind == "checkpoint":
        plan |= {"nth": int(rng.integers(1, 6)), "when": str(rng.choice(["mid", "after"]))}
    elif kind == "commit":
        plan["when"] = str(rng.choice(["before", "between"]))
    return plan


def _phase(job: Path) -> str:
    """What the files say a kill interrupted (for the summary)."""
    names = {p.name for p in job.iterdir()} if job.exists() else set()
    if "log.resume.mcap" in names:
        return "resume"
    if "checkpoint.pt" in names:
        return "fresh run after a checkpoint"
    return "start-up / before the first checkpoint"


def _cold_start_killed(job: Path, delay: float, sig: int) -> int:
    """A real `python -m pipelines.train` killed `delay` s after exec (during its imports)."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "pipelines.train", *ARGS, f"hydra.run.dir={job}"],
        cwd=ROOT,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    time.sleep(delay)
    proc.send_signal(sig)
    return proc.wait(timeout=60)


def _campaign(server, reference, tmp_path, sig: str, seed: int, faults_wanted: int = 20) -> collections.Counter:
    ref, lifetime = reference
    rng = np.random.default_rng(seed)
    signum = getattr(signal, "SIG" + sig)
    outcomes: collections.Counter = collections.Counter()
    faults, sequence, started = 0, 0, time.monotonic()
    allowed = {0, -signum} | ({143} if sig == "TERM" else set())  # never 1 (traceback) or 2 (an error)
    while faults < faults_wanted and time.monotonic() - started < TIME_BOUND_S:
        sequence += 1
        job = tmp_path / f"seq{sequence}" / "job"
        job.parent.mkdir()
        if sequence == 1:  # a cold start, signalled during the interpreter's imports
            code = _cold_start_killed(job, float(rng.uniform(0.05, 1.0)), signum)
            assert code in allowed, code
            outcomes[("cold start (imports)", code)] += 1
            faults += code == -signum
        for attempt in range(int(rng.integers(3, 9))):
            out = job.parent / f"attempt{attempt}.txt"
            plan = _plan(rng, sig)
            phase = _phase(job)
            pid = server.start(job, out, plan)
            if plan is None:
                time.sleep(float(rng.uniform(0.0, 0.7 * lifetime)))
                try:
                    os.kill(pid, signum)
                    if sig == "TERM" and rng.random() < 0.2:  # a scheduler's grace period running out
                        time.sleep(float(rng.uniform(0.0, 0.3)))
                        os.kill(pid, signal.SIGKILL)
                except ProcessLookupError:  # it had already finished; the server reaps it
                    pass
            code = server.wait(pid)
            assert code in allowed | {-signal.SIGKILL}, out.read_text()
            where = (
                f"planted: {plan['at']}" + (f" ({plan.get('when')})" if "when" in plan else "")
                if plan
                else f"random moment, {phase}"
            )
            outcomes[(where, code)] += 1
            faults += code in (-signum, 143, -signal.SIGKILL)
            if code == 0 and (job / "log.mcap").exists() and not any((job / n).exists() for n in LEFTOVERS):
                break  # finished (or skipped): nothing left to interrupt in this directory
        out = job.parent / "final.txt"
        code = server.wait(server.start(job, out))  # the plain re-run
        assert code == 0, out.read_text()
        scan, got = messages(job / "log.mcap")
        assert scan.complete and scan.metadata["pbrl_end"]["status"] == "complete"
        assert got == ref, f"sequence {sequence}: the log differs from the uninterrupted run"
        assert not [n for n in LEFTOVERS if (job / n).exists()], sorted(p.name for p in job.iterdir())
    assert faults >= faults_wanted, f"only {faults} faults within {TIME_BOUND_S} s"
    print(f"\nSIG{sig}: {faults} faults in {sequence} sequences, {time.monotonic() - started:.0f} s")
    for (where, code), n in sorted(outcomes.items()):
        print(f"  {where:45s} exit {code:5d}: {n}")
    return outcomes


def test_random_sigkills_then_one_rerun_give_the_uninterrupted_log(server, reference, tmp_path):
    _campaign(server, reference, tmp_path, "KILL", seed=11)


def test_random_sigterms_then_one_rerun_give_the_uninterrupted_log(server, reference, tmp_path):
    _campaign(server, reference, tmp_path, "TERM", seed=12)


@pytest.mark.parametrize("stagger", [False, True])
def test_second_process_on_a_directory_exits_2_and_touches_nothing(server, reference, tmp_path, stagger):
    """Started at the same moment (two forks back to back), and one while the other writes its log."""
    job = tmp_path / "job"
    first = server.start(
        job, tmp_path / "first.txt", {"at": "slow", "sleep": 0.05}
    )  # still running when the second starts
    if stagger:
        while not (job / "log.mcap").exists():
            time.sleep(0.005)
    second = server.start(job, tmp_path / "second.txt")
    codes = [server.wait(first), server.wait(second)]
    out = [(tmp_path / f).read_text() for f in ("first.txt", "second.txt")]
    assert sorted(codes) == [0, 2], out
    if stagger:
        assert codes == [0, 2], out
    loser = out[codes.index(2)]
    lines = [line for line in loser.splitlines() if line.strip()]
    assert len(lines) == 1 and "Traceback" not in loser, loser
    assert (
        lines[0].startswith(f"error: {job}: job directory is in use by pid ")
        and " on " in lines[0]
        and "started" in lines[0]
    )
    assert sorted(p.name for p in job.iterdir() if not p.name.startswith((".hydra", "train.log"))) == [
        ".pbrl.lock",
        "log.mcap",
    ]
    assert messages(job / "log.mcap")[1] == reference[0]
