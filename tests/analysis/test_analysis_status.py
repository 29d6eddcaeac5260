"""Analysis names a run whose job directory is locked `running`, and a log with damaged bytes
`damaged` (its records before the damage are used, and the report says so)."""

from __future__ import annotations

import warnings

import pytest
from helpers import compose_run
from mcap.reader import make_reader

from analysis.report import command as report
from analysis.tables.dataset import load_dir
from pbrl.job.lock import JobLock
from pbrl.loop import run

pytestmark = pytest.mark.slow  # runs holding job locks, damaged logs


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    root = tmp_path_factory.mktemp("runs")
    for name in ("a", "b"):
        run(compose_run(["budget.episodes=160", "seed=1" if name == "a" else "seed=2"]), root / name)
    return root


def test_locked_directory_is_running_and_damaged_log_is_damaged(runs, tmp_path):
    log = runs / "b" / "log.mcap"
    with open(log, "rb") as f:
        chunk = make_reader(f).get_summary().chunk_indexes[-1]
    data = bytearray(log.read_bytes())
    data[chunk.chunk_start_offset + chunk.chunk_length - 3] ^= 0x04
    log.write_bytes(bytes(data))
    with JobLock(runs / "a"), warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ds = load_dir(runs, progress=False)
        status = {r.run: r.status for r in ds.runs}
        assert status == {"a": "running", "b": "damaged"}
        damaged = next(r for r in ds.runs if r.run == "b")
        assert not damaged.complete and f"chunk at byte {chunk.chunk_start_offset}" in damaged.damage
        report.main([str(runs), "-o", str(tmp_path / "out"), "--formats", "png"])
    md = (tmp_path / "out" / "report.md").read_text()
    assert "- damaged (read in part): `" in md and "b/log.mcap" in md
