"""provenance.json: where a report folder's numbers came from.

`collect(runs, root, started, argv, expected)` -> a dict, `write(folder, ...)` writes it as
`provenance.json`:

    runs_commits   the commit(s) of pbrl that wrote the logs, from their metadata (`git_commit` or
                   `commit`; logs of schema 3 carry only `pbrl_version`, so the commit reads "unknown"),
                   with the pbrl_version values and how many runs each
    analysis       the analysis code's checkout: commit (git rev-parse HEAD), dirty (uncommitted changes
                   under it), or "unknown" outside a git checkout
    command        the exact command line (sys.argv unless given)
    machine        platform, Python, CPU model (/proc/cpuinfo), cores
    started_utc, wall_s   when the report began and how long it took (to the moment of writing)
    runs           the runs present (each run's folder, relative to the folder searched), and, when an
                   expected grid is given, the missing and the unexpected cells as task/condition/seedN
                   (`PAPER_GRID`: 2 tasks x 4 conditions x seeds 0-7; `expected_for` picks it for a folder
                   holding only its tasks and conditions, with no other setting told apart)

The report command writes it with one call after the report's files (`write(stage, ds.runs,
args.runs_dir, started, expected=expected_for(ds.runs))`, `started = time.time()` at its start).
"""

from __future__ import annotations

import json
import os
import platform
import subprocess
import sys
import time
from collections import Counter
from datetime import datetime, timezone
from pathlib import Path

NAME = "provenance.json"
UNKNOWN = "unknown"
COMMIT_KEYS = ("git_commit", "commit")  # metadata keys a log may carry its writer's commit under
PAPER_GRID = {
    "tasks": ["copy_memory", "pendulum_xy"],
    "conditions": ["true_return", "return_model", "reward_model", "no_memory"],
    "seeds": list(range(8)),
}
CODE = Path(__file__).resolve().parents[2]  # the checkout the analysis package runs from


def _git(args: list[str], cwd: Path) -> str | None:
    try:
        done = subprocess.run(["git", *args], cwd=cwd, capture_output=True, text=True, timeout=30)
    except (OSError, subprocess.TimeoutExpired):
        return None
    return done.stdout.strip() if done.returncode == 0 else None


def analysis_commit(code: Path = CODE) -> dict:
    """{"commit": HEAD or "unknown", "dirty": True/False (None when unknown), "path": the checkout}."""
    commit = _git(["rev-parse", "HEAD"], code)
    if commit is None:
        return {"commit": UNKNOWN, "dirty": None, "path": str(code)}
    status = _git(["status", "--porcelain", "--untracked-files=no", "--", "."], code)
    return {"commit": commit, "dirty": bool(status) if status is not None else None, "path": str(code)}


def cpu_model(cpuinfo: Path = Path("/proc/cpuinfo")) -> str:
    try:
        for line in cpuinfo.read_text().splitlines():
            if line.lower().startswith(("model name", "hardware", "cpu model")):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or UNKNOWN


def machine() -> dict:
    return {
        "platform": platform.platform(),
        "python": platform.python_version(),
        "cpu": cpu_model(),
        "cores": os.cpu_count(),
    }


def runs_commits(metadata: list[dict]) -> dict:
    """The writers' commits and pbrl versions over the runs' metadata, each with how many runs."""
    commits = Counter(next((m[k] for k in COMMIT_KEYS if m.get(k)), UNKNOWN) for m in metadata)
    versions = Counter(m.get("pbrl_version", UNKNOWN) for m in metadata)
    return {"commits": dict(sorted(commits.items())), "pbrl_versions": dict(sorted(versions.items()))}


def grid(present: list[dict], expected: dict | None) -> dict:
    """present: each run's identity (run, task, condition, seed). With `expected` (tasks, conditions, seeds):
    the missing cells and the runs outside the grid, as "task/condition/seedN"."""
    name = lambda t, c, s: f"{t}/{c}/seed{s}"
    out = {"present": sorted(i["run"] for i in present), "expected": expected}
    if expected is not None:
        want = {(t, c, int(s)) for t in expected["tasks"] for c in expected["conditions"] for s in expected["seeds"]}
        have = {(i["task"], i["condition"], int(i["seed"])) for i in present}
        out["missing"] = sorted(name(*r) for r in want - have)
        out["unexpected"] = sorted(name(*r) for r in have - want)
    return out


def expected_for(runs) -> dict | None:
    """PAPER_GRID when every run is one of its tasks and conditions and its group is its condition (a folder
    of the paper's grid, whole or in part), else None: a folder of other runs (other tasks, or settings
    told apart within a condition, as an experiment's sweep) is not measured against a grid it never
    meant to fill."""
    ids = [r.identity for r in runs]
    inside = all(
        i["task"] in PAPER_GRID["tasks"] and i["condition"] in PAPER_GRID["conditions"] and i["group"] == i["condition"]
        for i in ids
    )
    return PAPER_GRID if ids and inside else None


def collect(runs, root: Path, started: float, argv: list[str] | None = None, expected: dict | None = None) -> dict:
    """runs: loaded runs (analysis.tables.load.Run: metadata, identity); started: time.time() at the start."""
    return {
        "runs_dir": str(root),
        "runs_commits": runs_commits([r.metadata for r in runs]),
        "analysis": analysis_commit(),
        "command": list(sys.argv if argv is None else argv),
        "machine": machine(),
        "started_utc": datetime.fromtimestamp(started, timezone.utc).isoformat(timespec="seconds"),
        "wall_s": round(time.time() - started, 3),
        "runs": grid([r.identity for r in runs], expected),
    }


def write(
    folder: Path, runs, root: Path, started: float, argv: list[str] | None = None, expected: dict | None = None
) -> Path:
    """provenance.json into `folder` (the report's staging folder); returns its path."""
    path = Path(folder) / NAME
    path.write_text(json.dumps(collect(runs, root, started, argv, expected), indent=2, default=str) + "\n")
    return path
