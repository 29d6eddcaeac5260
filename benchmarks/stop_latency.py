"""SIGTERM-to-exit latency of a run: how long a SLURM grace period must be (README "On a cluster").

    python -m benchmarks.stop_latency --signals 30                                     # Pendulum-xy, reward model
    python -m benchmarks.stop_latency --signals 30 --label "ensemble of 5" model.ensemble=5

One run (`python -m pipelines.train`, a real process, seed 0, the full default budget) is stopped
and resumed again and again in one folder. Each start waits until the run's generation loop has
begun (a hook in the child writes a marker at its first generation, after a resume's copy of the
old log), then a uniformly random 0..--window s, sends SIGTERM and times until the process has
exited (wait4): the wall time, and the CPU time the process spent after the signal (its rusage at
exit less its /proc CPU time at the signal), which is what the stop takes on a core of its own
whatever else runs on the machine. Where the signal landed is read from the run's last line: inside a generation
("SIGTERM in generation") or at its end ("SIGTERM at generation"). The resume's copy is timed
apart (--copy): a signal during it waits for the copy. Prints a table and appends it to
benchmarks/results/stop_latency.md (or --out).
"""

from __future__ import annotations

import argparse
import os
import random
import re
import signal
import subprocess
import sys
import tempfile
import time
from datetime import datetime, timezone
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
# The child: pipelines.train as `python -m` runs it, with a marker written when the loop's first generation starts.
CHILD = """
import pathlib, runpy, sys
import pbrl.loop as t
marker, first = pathlib.Path(sys.argv[1]), t.generation
def hooked(parts, state):
    if not marker.exists():
        marker.write_text(str(state.generation))
    return first(parts, state)
t.generation = hooked
sys.argv = [str(pathlib.Path(t.__file__).parents[1] / "pipelines" / "train.py"), *sys.argv[2:]]
runpy.run_module("pipelines.train", run_name="__main__", alter_sys=True)
"""


def one_stop(args: list[str], job: Path, window: float, rng: random.Random) -> dict | None:
    """Start (or resume) the run, SIGTERM it at a random moment of its loop; None once it is complete."""
    marker = job.parent / "loop-started"
    marker.unlink(missing_ok=True)
    out = job.parent / "out.txt"
    with out.open("w") as f:
        proc = subprocess.Popen(
            [sys.executable, "-c", CHILD, str(marker), *args, f"hydra.run.dir={job}"],
            cwd=ROOT,
            stdout=f,
            stderr=subprocess.STDOUT,
        )
    while not marker.exists():
        if proc.poll() is not None:
            text = out.read_text()
            if proc.returncode == 0 and "skipped" in text:
                return None
            raise RuntimeError(f"the run ended before its loop started (exit {proc.returncode}):\n{text[-2000:]}")
        time.sleep(0.01)
    time.sleep(rng.uniform(0, window))
    if proc.poll() is not None:  # finished within the window
        return None
    cpu_before = _cpu_s(proc.pid)
    sent = time.monotonic()
    proc.send_signal(signal.SIGTERM)
    _, status, usage = os.wait4(proc.pid, 0)
    latency = time.monotonic() - sent
    proc.returncode = os.waitstatus_to_exitcode(status)
    text = out.read_text()
    where = re.search(r"SIGTERM (in|at) generation (\d+)", text)
    return {
        "load": os.getloadavg()[0],
        "latency_s": latency,
        "cpu_s": usage.ru_utime + usage.ru_stime - cpu_before,
        "code": proc.returncode,
        "where": {"in": "inside", "at": "at its end"}.get(where[1]) if where else "?",
        "generation": int(where[2]) if where else -1,
    }


def _cpu_s(pid: int) -> float:
    """User + system CPU seconds of a live process so far (/proc/<pid>/stat)."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def copy_time(job: Path) -> float:
    """Seconds the resume's copy of the folder's log takes (RunLog.copy_prefix of every generation)."""
    from pbrl.log.reader import read_metadata, scan_log
    from pbrl.log.writer import RunLog

    log = job / "log.mcap"
    generations = scan_log(log).counts.get("/generation", 0)
    with tempfile.TemporaryDirectory() as d:
        target = RunLog(Path(d) / "copy.mcap", {k: v for k, v in read_metadata(log).items()})
        start = time.perf_counter()
        target.copy_prefix(log, before_generation=generations)
        elapsed = time.perf_counter() - start
        target.close("interrupted", generations=generations)
    return elapsed


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--signals", type=int, default=30, help="SIGTERMs to send (the run is resumed after each)")
    p.add_argument(
        "--window", type=float, default=5.0, help="seconds after the loop starts within which the signal lands"
    )
    p.add_argument("--label", default="", help="a name for this configuration in the table")
    p.add_argument("--seed", type=int, default=0, help="random moments (not the run's seed, which is 0)")
    p.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results" / "stop_latency.md")
    p.add_argument("overrides", nargs="*", help="Hydra overrides after task=pendulum_xy condition=reward_model")
    a = p.parse_args(argv)
    args = ["task=pendulum_xy", "condition=reward_model", "log.progress=false", *a.overrides]
    rng = random.Random(a.seed)
    stops = []
    with tempfile.TemporaryDirectory() as d:
        job = Path(d) / "job"
        while len(stops) < a.signals:
            stop = one_stop(args, job, a.window, rng)
            if stop is None:
                break
            stops.append(stop)
            print(
                f"{len(stops):3d}  {stop['latency_s']:7.3f} s wall  {stop['cpu_s']:6.3f} s CPU  exit {stop['code']}  "
                f"{stop['where']} generation {stop['generation']}  load {os.getloadavg()[0]:.1f}",
                flush=True,
            )
        copy_s = copy_time(job) if (job / "log.mcap").exists() else float("nan")
        size_mb = (job / "log.mcap").stat().st_size / 1e6 if (job / "log.mcap").exists() else float("nan")
    walls, cpus = sorted(s["latency_s"] for s in stops), sorted(s["cpu_s"] for s in stops)
    inside = sum(s["where"] == "inside" for s in stops)
    loads = [s["load"] for s in stops]
    when = datetime.now(timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    load = os.getloadavg()[0]
    lines = [
        f"## {a.label or 'Pendulum-xy, reward model'} ({' '.join(args)})",
        "",
        f"{when}, {os.cpu_count()} cores, load average {min(loads, default=load):.1f}-{max(loads, default=load):.1f} (other work); {len(stops)} SIGTERMs at random moments of the loop "
        f"(window {a.window:g} s after the loop started; {inside} inside a generation, {len(stops) - inside} at its end), "
        f"up to generation {max((s['generation'] for s in stops), default=-1)}; exit codes {sorted({s['code'] for s in stops})}.",
        "",
        "| SIGTERM to exit | wall s | CPU s after the signal |",
        "| --- | ---: | ---: |",
        *(
            f"| {name} | {walls[i]:.3f} | {cpus[i]:.3f} |"
            for name, i in (
                ("median", len(walls) // 2),
                ("90th percentile", int(0.9 * (len(walls) - 1))),
                ("worst", -1),
            )
            if walls
        ),
        f"| the resume's copy of the {size_mb:.0f} MB log at the end (a signal during it waits for it) | {copy_s:.3f} | |",
        "",
    ]
    text = "\n".join(lines)
    print(text)
    a.out.parent.mkdir(parents=True, exist_ok=True)
    with a.out.open("a") as f:
        f.write(text + "\n")


if __name__ == "__main__":
    main()
