"""Strings from a log are data, never paths, markup or mathtext: a log whose metadata holds `../`,
`$...$` and `<script>` gives a report and a replay inside -o, escaped."""

from __future__ import annotations

import json

import pytest

from analysis import replay, report
from helpers import compose_run
from pbrl.log import schema
from pbrl.log.reader import iter_log, read_metadata
from pbrl.log.writer import RunLog
from pbrl.train import run

pytestmark = pytest.mark.slow  # a report and replays of logs with hostile names

EVIL_TASK = "../../escaped"
EVIL_CONDITION = r"$\foo{$ <script>alert(1)</script> [x](http://e)"
EVIL_REASON = r"<img src=x onerror=alert(1)> $\frac{$"


@pytest.fixture(scope="module")
def evil_dir(tmp_path_factory):
    """A real short run's records under metadata rewritten with hostile strings."""
    base = tmp_path_factory.mktemp("evil")
    run(compose_run(["budget.episodes=96", "checkpoint.every=1"]), base / "real")
    meta = read_metadata(base / "real" / "log.mcap")
    meta |= {"task": EVIL_TASK, "condition": EVIL_CONDITION}
    config = json.loads(meta["config"])
    config["condition"]["name"] = EVIL_CONDITION
    meta["config"] = json.dumps(config)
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
    assert "<script>" not in md and "<img" not in md and "&lt;script&gt;" in md
    assert r"\$\\foo{\$" in md  # `$` escaped: no math, no markup
    assert (out / "figure2.png").stat().st_size > 0  # mathtext off: `$\foo{$` in a label did not crash it
    _inside(evil_dir, out)


def test_replay_stays_inside_out(evil_dir):
    out = evil_dir / "replays"
    assert replay.main([str(evil_dir / "runs"), "-o", str(out), "--generations", "last"]) in (0, None)
    files = list(out.iterdir())
    assert len(files) == 1 and files[0].suffix == ".rrd" and ".." not in files[0].name and "/" not in files[0].name
    _inside(evil_dir, out)
