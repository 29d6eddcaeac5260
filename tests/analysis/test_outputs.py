"""Outputs are complete or absent: the staging and commit of analysis.outputs, and real SIGKILLs at
random moments of `analysis.report`, `analysis.export --format csv` and `analysis.replay`."""

from __future__ import annotations

import json
import os
import random
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from analysis.outputs import JOURNAL, MARKER, OutputFolder, marked_files, partial_file

ROOT = Path(__file__).resolve().parents[2]
RERUN = shutil.which("rerun") or str(Path(sys.executable).with_name("rerun"))


def test_commit_replaces_the_previous_result_and_leaves_other_files(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "README.md").write_text("written by hand")
    for files in (["a.csv", "b.csv", "report.md"], ["a.csv", "report.md"]):
        folder = OutputFolder(out, "t", main="report.md")
        with folder as stage:
            assert stage.parent == out and stage.name.startswith(".partial-t-")
            for name in files:
                (stage / name).write_text(f"new {name}")
            assert marked_files(out) in (None, ["a.csv", "b.csv", "report.md"])  # nothing moved before commit
            folder.commit()
        assert marked_files(out) == sorted(files, key=lambda n: n == "report.md")  # the main file last
        assert {p.name for p in out.iterdir()} == {*files, MARKER, "README.md"}  # b.csv of the first result is gone
    assert (out / "README.md").read_text() == "written by hand"
    assert json.loads((out / MARKER).read_text())["tool"] == "t"


def test_an_error_leaves_the_previous_result_and_no_staging(tmp_path):
    out = tmp_path / "out"
    folder = OutputFolder(out, "t", main="report.md")
    with folder as stage:
        (stage / "report.md").write_text("first")
        folder.commit()
    with pytest.raises(RuntimeError):
        with OutputFolder(out, "t", main="report.md") as stage:
            (stage / "report.md").write_text("second")
            raise RuntimeError("disk full, say")
    assert (out / "report.md").read_text() == "first" and marked_files(out) == ["report.md"]
    assert not list(out.glob(".partial-*"))


def test_a_killed_runs_staging_is_removed_by_the_next(tmp_path):
    out = tmp_path / "out"
    dead = subprocess.run(
        [sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True
    ).stdout.strip()
    (out / f".partial-t-{dead}").mkdir(parents=True)
    (out / f".partial-t-{dead}" / "report.md").write_text("half")
    alive = out / f".partial-t-{os.getppid()}"  # a live process's (another report running now)
    alive.mkdir()
    with OutputFolder(out, "t"):
        pass
    assert not (out / f".partial-t-{dead}").exists() and alive.exists()
    with partial_file(out / "x.rrd") as tmp:
        assert tmp.name.startswith(".x.rrd.partial-") and tmp.suffix != ".rrd"
        tmp.write_text("data")
    assert (out / "x.rrd").read_text() == "data" and not list(out.glob(".x.rrd.partial-*"))


_KILL_MID_COMMIT = """
import os, signal, sys
from analysis import outputs
real, moved = os.replace, []
def replace(src, dst):
    real(src, dst)
    moved.append(dst)
    if len(moved) == 3:  # the journal, then two of the three files
        os.kill(os.getpid(), signal.SIGKILL)
outputs.os.replace = replace
folder = outputs.OutputFolder(sys.argv[1], "t", main="report.md")
with folder as stage:
    for name in ("a.csv", "b.csv", "report.md"):
        (stage / name).write_text("new " + name)
    folder.commit()
"""


@pytest.mark.parametrize("previous", [False, True])
def test_a_kill_inside_a_commit_leaves_a_journal_and_the_next_run_removes_the_half(tmp_path, previous):
    out = tmp_path / "out"
    out.mkdir()
    (out / "README.md").write_text("written by hand")
    if previous:
        folder = OutputFolder(out, "t", main="report.md")
        with folder as stage:
            (stage / "report.md").write_text("old")
            (stage / "old.csv").write_text("old")
            folder.commit()
    child = subprocess.run(
        [sys.executable, "-c", _KILL_MID_COMMIT, str(out)], cwd=ROOT, env={**os.environ, "PYTHONPATH": str(ROOT)}
    )
    assert child.returncode == -signal.SIGKILL
    visible = {p.name for p in out.iterdir() if not p.name.startswith(".")}
    assert visible == {"README.md", "a.csv", "b.csv"}  # the old result gone, the main file not yet in place
    assert marked_files(out) is None and json.loads((out / JOURNAL).read_text())["files"] == [
        "a.csv",
        "b.csv",
        "report.md",
    ]
    with OutputFolder(out, "u"):  # another tool's run leaves the half alone
        pass
    assert (out / JOURNAL).exists() and (out / "a.csv").exists()
    with OutputFolder(out, "t"):
        pass
    assert {p.name for p in out.iterdir()} == {"README.md"}


def _command(tool: str, src: Path, out: Path) -> list[str]:
    base = [sys.executable, "-m"]
    return {
        "report": [*base, "analysis.report", str(src), "-o", str(out), "--no-progress", "--formats", "png"],
        "export": [*base, "analysis.export", str(src), "-o", str(out), "--format", "csv", "--no-progress"],
        "replay": [*base, "analysis.replay", str(src), "-o", str(out), "--no-progress", "--generations", "all"],
        "replay_file": [
            *base,
            "analysis.replay",
            str(src / "return_model" / "seed1"),
            "-o",
            str(out / "x.rrd"),
            "--no-progress",
            "--generations",
            "all",
        ],
    }[tool]


def _check(tool: str, out: Path, whole: set[str]) -> str:
    """Complete (every file the marker lists is there), absent (no result file at all) or cut in a
    commit (some of the new result's files, the main file not among them, beside a journal that the
    next run of the tool acts on: no result file is left after it); which one."""
    if tool == "replay_file":
        rrd = out / "x.rrd"
        if not rrd.exists():
            return "absent"
        assert subprocess.run([RERUN, "rrd", "verify", str(rrd)], capture_output=True).returncode == 0
        return "complete"
    listed = marked_files(out)
    results = {p.name for p in out.iterdir() if not p.name.startswith(".")} - {MARKER} if out.exists() else set()
    if listed is None:
        if not results:
            return "absent"
        assert (out / JOURNAL).exists(), f"{tool}: {sorted(results)} without a completion marker or a journal"
        assert results <= whole and "report.md" not in results, (tool, results)
        with OutputFolder(out, f"analysis.{tool}"):  # the next run of the tool, up to its staging
            pass
        assert not {p.name for p in out.iterdir() if not p.name.startswith(".")}, f"{tool}: left after the next run"
        return "cut in a commit"
    listed = {f for f in listed if not f.startswith(".")}  # .figures.json: the figure cache's keys
    assert listed == results, (listed, results)
    if tool == "report":
        assert "## Runs" in (out / "report.md").read_text()
    return "complete"


@pytest.mark.slow
@pytest.mark.parametrize("tool", ["report", "export", "replay", "replay_file"])
def test_a_kill_at_a_random_moment_leaves_a_complete_result_or_none(runs_dir, tmp_path, tool):
    src = tmp_path / "runs"
    shutil.copytree(runs_dir / "copy_memory", src)
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    start = time.monotonic()
    subprocess.run(_command(tool, src, tmp_path / "whole"), cwd=ROOT, env=env, check=True, capture_output=True)
    took = time.monotonic() - start
    whole = {p.name for p in (tmp_path / "whole").iterdir()}
    assert _check(tool, tmp_path / "whole", whole) == "complete"
    rng = random.Random(20 + len(tool))
    seen = []
    for k, at in enumerate([rng.uniform(0.3, 1.0) * took for _ in range(3)] + [0.95 * took]):
        out = tmp_path / f"killed{k}"
        if k == 3:  # over a previous complete result: it goes only once the new one is whole
            shutil.copytree(tmp_path / "whole", out)
        proc = subprocess.Popen(
            _command(tool, src, out), cwd=ROOT, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
        )
        time.sleep(at)
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        seen.append(_check(tool, out, whole))
    assert seen  # each state was complete or absent; which one depends on the moment
