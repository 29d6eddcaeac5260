"""Issue 28, case 4: the cache never changes a number without a word. A cached table edited in place
(its metadata kept) fails its digest and the log is read instead, with one warning; `report --verify`
compares every cache with its log; the cache's folder and files are real (no symlink is followed, a
FIFO is a miss), empty cached metadata is a miss, and killed writes' temporary files are removed."""

from __future__ import annotations

import json
import os
import shutil

import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from helpers import compose_run

from analysis.report import command as report
from analysis.tables.cache import FOLDER, Cache, CacheWarning, log_key
from analysis.tables.load import load_run
from pbrl.loop import run


@pytest.fixture(scope="module")
def source(tmp_path_factory):
    root = tmp_path_factory.mktemp("cache_integrity")
    run(compose_run(["budget.episodes=64", "seed=0"]), root / "run")
    return root / "run" / "log.mcap"


@pytest.fixture
def log(source, tmp_path):
    """A fresh copy of the log, its cache written."""
    (tmp_path / "r").mkdir()
    dst = tmp_path / "r" / "log.mcap"
    shutil.copy2(source, dst)
    load_run(dst)
    assert (dst.parent / FOLDER / "log.mcap.episodes.parquet").is_file()
    return dst


def _edit(file, change):
    """Rewrite a cached table with `change` applied, its key-value metadata kept (a naive edit)."""
    table = pq.read_table(file)
    edited = pa.Table.from_pandas(change(table.to_pandas()), preserve_index=False)
    pq.write_table(edited.replace_schema_metadata(table.schema.metadata), file)


def _final(path, cache=Cache()):
    run = load_run(path, cache=cache)
    g = run.tables["generations"]
    return float(g["mean_best8"].tail(100).mean())


def test_a_table_edited_in_place_is_announced_and_read_from_the_log(log):
    truth = _final(log, None)
    _edit(log.parent / FOLDER / "log.mcap.generations.parquet", lambda f: f.assign(mean_best8=f["mean_best8"] + 5))
    with pytest.warns(CacheWarning, match="does not match its digest"):
        assert _final(log) == truth


def test_empty_cached_metadata_is_a_miss(log):
    truth = _final(log, None)
    for file in (log.parent / FOLDER).glob("*.parquet"):
        table = pq.read_table(file)
        meta = dict(table.schema.metadata)
        inner = json.loads(meta[b"pbrl_cache"])
        inner["metadata"] = {}
        meta[b"pbrl_cache"] = json.dumps(inner).encode()
        pq.write_table(table.replace_schema_metadata(meta), file)
    with pytest.warns(CacheWarning):
        assert _final(log) == truth


def test_report_verify_names_a_cache_that_differs_from_its_log(log, tmp_path, capsys, monkeypatch):
    from analysis.tables import cache as cache_mod

    monkeypatch.setattr(cache_mod, "table_digest", lambda frame, metadata, end: "same")  # digest blind to edits
    load_run(log)  # cached again with the blind digest
    _edit(log.parent / FOLDER / "log.mcap.generations.parquet", lambda f: f.assign(mean_best8=f["mean_best8"] + 5))
    out = tmp_path / "out"
    assert report.main([str(log.parent), "-o", str(out), "--verify", "--formats", "png", "--no-progress"]) == 0
    assert "its cached generations differ from the log" in capsys.readouterr().err


def test_a_symlinked_cache_folder_is_never_written_through(source, tmp_path):
    (tmp_path / "r").mkdir()
    log = tmp_path / "r" / "log.mcap"
    shutil.copy2(source, log)
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    os.symlink(elsewhere, log.parent / FOLDER)
    load_run(log)
    assert list(elsewhere.iterdir()) == []


def test_a_fifo_in_place_of_a_cached_table_is_a_miss(log):
    truth = _final(log, None)
    file = log.parent / FOLDER / "log.mcap.models.parquet"
    file.unlink()
    os.mkfifo(file)
    assert Cache().lookup(log, log_key(log), ("models",)) is None
    assert _final(log) == truth


def test_a_killed_writes_temporary_file_is_removed(log):
    stale = log.parent / FOLDER / ".log.mcap.episodes.parquet.999999999-abcd.tmp"
    stale.write_bytes(b"half")
    for file in (log.parent / FOLDER).glob("*.parquet"):
        file.unlink()
    load_run(log)
    assert not stale.exists()


def test_a_category_column_edited_in_place_fails_its_digest_too(log):
    """The episodes' role is a category, digested by its codes: relabelling a row is caught."""
    truth = load_run(log, cache=None).tables["episodes"]["role"].tolist()

    def relabel(f):
        f = f.copy()
        f.loc[0, "role"] = "eval" if f.loc[0, "role"] != "eval" else "child"
        return f

    _edit(log.parent / FOLDER / "log.mcap.episodes.parquet", relabel)
    with pytest.warns(CacheWarning, match="does not match its digest"):
        assert load_run(log).tables["episodes"]["role"].tolist() == truth


def test_a_cached_read_gives_the_wall_time_of_the_logs_summary(log):
    from mcap.reader import make_reader

    with open(log, "rb") as f:
        stats = make_reader(f).get_summary().statistics
    want = (stats.message_end_time - stats.message_start_time) / 1e9
    hit = Cache().lookup(log, log_key(log), ("episodes",))
    assert hit is not None and hit.wall_s == want
    assert load_run(log).wall_s == want == load_run(log, cache=None).wall_s
