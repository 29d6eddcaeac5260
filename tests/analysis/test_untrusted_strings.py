"""Strings from a log are data, never paths, markup or mathtext: a log whose metadata holds `../`,
hostile strings (a folder name, an end record's reason) give a report and a replay inside -o, escaped."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
from helpers import compose_run

from analysis.commands import replay
from analysis.report import command as report
from pbrl.log import schema
from pbrl.log.reader import iter_log, read_metadata
from pbrl.log.writer import RunLog
from pbrl.loop import run

pytestmark = pytest.mark.slow  # a report and replays of logs with hostile names

ROOT = Path(__file__).resolve().parents[2]

EVIL_REASON = r"<img src=x onerror=alert(1)> $\frac{$"


@pytest.fixture(scope="module")
def evil_dir(tmp_path_factory):
    """A real short run's records under metadata rewritten with hostile strings."""
    base = tmp_path_factory.mktemp("evil")
    run(compose_run(["budget.episodes=96", "checkpoint.every=1"]), base / "real")
    meta = read_metadata(base / "real" / "log.mcap")
    # task and condition stay the config's: a log whose metadata disagrees with its config, or whose
    # config fails validate, is named altered and left out (tests/analysis/test_record_checks.py)
    job = base / "runs" / "a$b<i>" / "seed0"
    job.mkdir(parents=True)
    log = RunLog(job / "log.mcap", meta)
    for topic, message, log_time in iter_log(base / "real" / "log.mcap", classes=schema.MESSAGES):
        log._write(topic, message, log_time)
    log.close("failed", generations=3, reason=EVIL_REASON)
    return base


def _inside(root, out) -> None:
    """Nothing was written beside `out` (or above `root`, where `../../` would lead)."""
    assert {p.name for p in root.iterdir()} <= {"real", "runs", "report", "replays"}
    assert not list(root.parent.glob("*escaped*")) and not list(root.parent.parent.glob("*escaped*"))
    assert out.is_dir() and all(out in p.parents for p in out.rglob("*"))


def test_report_escapes_and_stays_inside_out(evil_dir):
    out = evil_dir / "report"
    assert report.main([str(evil_dir / "runs"), "-o", str(out), "--formats", "png"]) in (0, None)
    md = (out / "report.md").read_text()
    assert "<img" not in md and "&lt;img src=x onerror=alert(1)&gt;" in md  # the end record's reason, escaped
    assert (out / "figure2.png").stat().st_size > 0  # mathtext off: `$\foo{$` in a label did not crash it
    _inside(evil_dir, out)


def test_replay_stays_inside_out(evil_dir):
    out = evil_dir / "replays"
    assert replay.main([str(evil_dir / "runs"), "-o", str(out), "--generations", "last"]) in (0, None)
    assert (out / "complete.json").is_file()  # the folder's completion marker (analysis.outputs)
    files = [p for p in out.iterdir() if p.name != "complete.json"]
    assert len(files) == 1 and files[0].suffix == ".rrd" and ".." not in files[0].name and "/" not in files[0].name
    _inside(evil_dir, out)


def _run(name: str, task: str = "copy_memory", seed: int = 0):
    from analysis.tables.load import Run

    return Run(
        path=Path(name) / "log.mcap",
        run=name,
        metadata={"task": task, "condition": "return_model", "seed": str(seed)},
        end={},
        complete=True,
        error="",
        tables={},
    )


def test_replay_names_never_collide(tmp_path):
    runs = [_run("a/b/r"), _run("a_b/r"), _run("A_b/r"), _run("x", seed=1)]
    paths = replay.outputs(runs, tmp_path)
    assert len({p.name.casefold() for p in paths}) == 4  # distinct even on a case-insensitive file system
    assert paths[3].name == "copy_memory-return_model-seed1.rrd"  # a name of its own stays as it was
    assert all(p.parent == tmp_path for p in paths)


def test_the_path_guard_is_a_real_check_also_under_python_O(tmp_path):
    code = (
        "import sys; from pathlib import Path; from analysis.commands import replay; from analysis.tables.load import Run\n"
        "replay.safe_file_name = lambda text, limit=150: '../outside'\n"
        "run = Run(Path('r/log.mcap'), 'r', {'task': 't', 'condition': 'c', 'seed': '0'}, {}, True, '', {})\n"
        "try:\n    replay.outputs([run, run], Path(sys.argv[1]))\nexcept ValueError as err:\n    print('refused:', err)\n"
    )
    res = subprocess.run(
        [sys.executable, "-O", "-c", code, str(tmp_path / "out")], capture_output=True, text=True, cwd=ROOT, timeout=300
    )
    assert "refused:" in res.stdout and "would leave -o" in res.stdout, res.stdout + res.stderr
