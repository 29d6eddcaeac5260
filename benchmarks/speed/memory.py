"""Peak resident memory of a run, in fresh subprocesses, at two budgets: flat in the number of episodes."""

from __future__ import annotations

import contextlib
import json
import os
import resource
import subprocess
import sys

from benchmarks.speed.common import EPISODES_PER_GENERATION, ROOT
from benchmarks.speed.runs import timed_run


def child_run(task: str, condition: str, episodes: int) -> None:
    """Entry point of the memory subprocess: one run, then its peak RSS as a JSON line."""
    generations = episodes // EPISODES_PER_GENERATION
    result = timed_run(task, condition, generations)
    result["max_rss_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024  # KiB on Linux
    result["rss_end_mb"] = _current_rss_mb()
    print(json.dumps(result))


def _current_rss_mb() -> float | None:
    with contextlib.suppress(OSError, StopIteration):
        line = next(line for line in open("/proc/self/status") if line.startswith("VmRSS:"))
        return int(line.split()[1]) / 1024
    return None


def peak_memory(task: str, condition: str, budgets: tuple[int, ...]) -> dict:
    """One fresh process per budget (`python -m benchmarks.speed --child-run ...`, this checkout's code)."""
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(p for p in (str(ROOT), os.environ.get("PYTHONPATH", "")) if p)}
    runs = []
    for episodes in budgets:
        cmd = [sys.executable, "-m", "benchmarks.speed", "--child-run", task, condition, str(episodes)]
        out = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True)
        if out.returncode != 0:
            raise RuntimeError(f"memory run failed:\n{out.stderr[-3000:]}")
        r = json.loads(out.stdout.strip().splitlines()[-1])
        runs.append(
            {k: r[k] for k in ("train_episodes", "generations", "preferences", "max_rss_mb", "rss_end_mb", "wall_s")}
        )
    growth = runs[-1]["max_rss_mb"] - runs[0]["max_rss_mb"]
    return {"task": task, "condition": condition, "runs": runs, "growth_mb": growth}
