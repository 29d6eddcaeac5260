"""analysis.cache: reports from a warm cache equal reports read from the logs; a log changed after
caching (a resume, an edit behind valid CRCs) is read again; damaged, cut and running logs are never
cached; two analyses at once leave one valid cache; --no-cache and --cache-dir."""

from __future__ import annotations

import multiprocessing
import os
import shutil
import signal
import struct
import subprocess
import sys
import time
import zlib
from pathlib import Path

import pandas as pd
import pytest
from helpers import compose_run
from mcap.reader import make_reader

import analysis.tables.load as load
from analysis.export import main as export_main
from analysis.metrics.variants import finals
from analysis.report.command import main as report_main
from analysis.tables import cache as cache_mod
from analysis.tables.cache import FOLDER, Cache, log_key
from analysis.tables.dataset import Dataset, load_dir
from analysis.tables.load import TABLES, find_logs, load_run
from pbrl.job.lock import JobLock
from pbrl.log import schema
from pbrl.log.reader import iter_log
from pbrl.loop import run

ROOT = Path(__file__).resolve().parents[2]


def _cache_files(root: Path) -> list[Path]:
    return sorted(p for p in root.rglob("*") if FOLDER in p.parts and p.is_file())


def _logs_unread(monkeypatch) -> None:
    """Reading a log from here on fails the test (forked workers inherit the patch)."""

    def refuse(path, *args, **kwargs):
        raise AssertionError(f"{path} was read although its cache is valid")

    monkeypatch.setattr(load, "iter_log", refuse)


def _same_runs(a: Dataset, b: Dataset) -> None:
    assert [r.path for r in a.runs] == [r.path for r in b.runs]
    for x, y in zip(a.runs, b.runs):
        assert (x.run, x.metadata, x.end, x.status, x.complete) == (y.run, y.metadata, y.end, y.status, y.complete)
    for name in a.tables:
        pd.testing.assert_frame_equal(a.tables[name], b.tables[name], check_exact=True)
        assert (a.tables[name].dtypes == b.tables[name].dtypes).all()


@pytest.fixture
def runs(runs_dir, tmp_path) -> Path:
    """A private copy of the shared logs, without any cache other tests left beside them."""
    out = tmp_path / "runs"
    shutil.copytree(runs_dir, out, ignore=shutil.ignore_patterns(FOLDER))
    return out


@pytest.mark.slow
def test_a_warm_report_equals_the_report_read_from_the_logs(runs, tmp_path, monkeypatch):
    assert report_main([str(runs), "-o", str(tmp_path / "direct"), "--no-cache", "--no-progress"]) == 0
    assert not _cache_files(runs)  # --no-cache writes nothing
    assert report_main([str(runs), "-o", str(tmp_path / "cold"), "--no-progress"]) == 0
    cached = _cache_files(runs)
    assert len(cached) == len(find_logs(runs)) * len(TABLES)
    _logs_unread(monkeypatch)
    assert report_main([str(runs), "-o", str(tmp_path / "warm"), "--no-progress"]) == 0
    written = sorted(p.name for p in (tmp_path / "direct").iterdir() if p.suffix in (".csv", ".md"))
    assert "report.md" in written and "generations.csv" in written
    for name in written:
        direct = (tmp_path / "direct" / name).read_bytes()
        assert (tmp_path / "cold" / name).read_bytes() == direct, name
        assert (tmp_path / "warm" / name).read_bytes() == direct, name


@pytest.mark.slow
def test_cached_tables_equal_the_logs_record_for_record(runs, monkeypatch):
    direct = load_dir(runs, progress=False, cache=None)
    load_dir(runs, progress=False)  # writes the cache
    _logs_unread(monkeypatch)
    _same_runs(direct, load_dir(runs, progress=False))
    _same_runs(direct, load_dir(runs, progress=False, jobs=1))
    ds = load_dir(runs, progress=False, tables=("generations",))  # one table: its file alone
    pd.testing.assert_frame_equal(ds.generations, direct.generations, check_exact=True)


@pytest.mark.slow
def test_variants_and_export_read_through_the_cache(runs, tmp_path, monkeypatch):
    direct = finals([runs], ["model.init"], cache=None)
    assert export_main([str(runs), "-o", str(tmp_path / "a"), "--no-arrays", "--no-cache", "--no-progress"]) == 0
    load_dir(runs, progress=False)
    _logs_unread(monkeypatch)
    pd.testing.assert_frame_equal(finals([runs], ["model.init"]), direct)
    assert export_main([str(runs), "-o", str(tmp_path / "b"), "--no-arrays", "--no-progress"]) == 0
    for name in TABLES:
        a, b = pd.read_parquet(tmp_path / "a" / f"{name}.parquet"), pd.read_parquet(tmp_path / "b" / f"{name}.parquet")
        pd.testing.assert_frame_equal(a, b, check_exact=True)
        assert not {"observations", "actions", "rewards"} & set(a.columns)


def test_no_cache_ignores_a_valid_entry_and_cache_dir_moves_it(runs, tmp_path):
    log = find_logs(runs)[0]
    real = load_run(log, cache=None)
    key = log_key(log)
    forged = {n: f.assign(generation=f["generation"] + 1000) for n, f in real.tables.items()}
    assert Cache().store(log, key, real.metadata, real.end, forged)  # an entry whose tables differ from the log's
    assert load_run(log).tables["generations"]["generation"].min() == 1000  # used: it is this log's key
    assert load_run(log, cache=None).tables["generations"]["generation"].min() == 0  # --no-cache reads the log

    elsewhere = tmp_path / "cache"
    shutil.rmtree(log.parent / FOLDER)
    got = load_run(log, cache=Cache(elsewhere))
    assert not (log.parent / FOLDER).exists() and len(list(elsewhere.rglob("*.parquet"))) == len(TABLES)
    assert Cache(elsewhere).lookup(log, key, TABLES) is not None
    pd.testing.assert_frame_equal(got.tables["episodes"], real.tables["episodes"], check_exact=True)


def _edit_behind_valid_crcs(log: Path) -> float:
    """Change the first /generation record's mean_best8 in place (same size), recompute its chunk's
    CRC, and give the file back its modification time. Returns the new value. Needs uncompressed chunks."""
    data = bytearray(log.read_bytes())
    stat = log.stat()
    _, msg, _ = next(iter_log(log, topics={"/generation"}, classes=schema.MESSAGES))
    old = msg.SerializeToString()
    msg.mean_best8 += 1.0
    new = msg.SerializeToString()
    assert len(new) == len(old)
    at = data.find(old)
    with open(log, "rb") as f:
        chunks = make_reader(f).get_summary().chunk_indexes
    chunk = max((c for c in chunks if c.chunk_start_offset < at), key=lambda c: c.chunk_start_offset)
    assert chunk.compression == ""
    data[at : at + len(old)] = new
    head = chunk.chunk_start_offset + 9  # past the opcode and record length
    usize = struct.unpack_from("<Q", data, head + 16)[0]
    records = head + 8 + 8 + 8 + 4 + 4 + 8  # times, size, crc, compression "" (length 0), data length
    struct.pack_into("<I", data, head + 24, zlib.crc32(data[records : records + usize]))
    log.write_bytes(bytes(data))
    os.utime(log, ns=(stat.st_atime_ns, stat.st_mtime_ns))
    assert log.stat().st_size == stat.st_size and log.stat().st_mtime_ns == stat.st_mtime_ns
    return msg.mean_best8


def test_a_log_edited_behind_valid_crcs_is_read_again(tmp_path):
    job = tmp_path / "job"
    run(compose_run(["task=copy_memory", "budget.episodes=160", "log.compression=none"]), job)
    log = job / "log.mcap"
    before = load_run(log).tables["generations"]["mean_best8"].iloc[0]
    key = log_key(log)
    value = _edit_behind_valid_crcs(log)
    direct = load_run(log, cache=None)
    assert (
        direct.status == "complete" and direct.tables["generations"]["mean_best8"].iloc[0] == value != before
    )  # valid
    assert log_key(log) != key
    assert load_run(log).tables["generations"]["mean_best8"].iloc[0] == value
    pf = Cache().files(log, ["generations"])["generations"]
    assert pd.read_parquet(pf)["mean_best8"].iloc[0] == value  # the entry was rewritten for the new key


def test_the_key_covers_every_part_of_the_log_and_the_code(runs, monkeypatch):
    log = find_logs(runs)[0]
    key = log_key(log)
    assert key == log_key(log) and len(key) == 64
    os.utime(log, ns=(log.stat().st_atime_ns, log.stat().st_mtime_ns + 1))  # touched
    assert log_key(log) != key
    touched = log_key(log)
    monkeypatch.setattr(cache_mod, "FORMAT", "test")  # a new cache format or other reading code
    cache_mod._code_digest.cache_clear()
    assert log_key(log) != touched
    monkeypatch.undo()
    cache_mod._code_digest.cache_clear()
    assert log_key(log) == touched


@pytest.mark.slow
def test_a_log_appended_by_a_resume_is_read_again(tmp_path):
    """SIGTERM closes the log as `interrupted` (a finished file, so it is cached); the resume replaces
    it by the whole run's log, whose tables the next analysis must show."""
    job = tmp_path / "job"
    args = [
        "task=copy_memory",
        "condition=return_model",
        "budget.episodes=19200",
        "seed=3",
        "checkpoint.every=40",
        "log.progress=false",
    ]
    proc = subprocess.Popen(
        [sys.executable, "-m", "pipelines.train", *args, f"hydra.run.dir={job}"],
        cwd=ROOT,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    deadline = time.time() + 60
    while not (job / "checkpoint.pt").exists():
        assert proc.poll() is None and time.time() < deadline
        time.sleep(0.02)
    time.sleep(0.3)
    proc.send_signal(signal.SIGTERM)
    assert proc.wait(timeout=30) == 143
    log = job / "log.mcap"
    first = load_run(log)
    assert first.status == "interrupted" and _cache_files(job)
    assert 0 < len(first.tables["generations"]) < 600
    out = subprocess.run(
        [sys.executable, "-m", "pipelines.train", *args, f"hydra.run.dir={job}"],
        cwd=ROOT,
        capture_output=True,
        text=True,
    )
    assert out.returncode == 0, out.stderr
    direct = load_run(log, cache=None)
    assert direct.status == "complete" and len(direct.tables["generations"]) == 600
    again = load_run(log)
    assert again.status == "complete" and again.end == direct.end
    for name in TABLES:
        pd.testing.assert_frame_equal(again.tables[name], direct.tables[name], check_exact=True)


def test_damaged_cut_and_running_logs_are_never_cached(runs, tmp_path):
    logs = find_logs(runs)
    damaged, cut, running = logs[0], logs[1], logs[2]
    data = bytearray(damaged.read_bytes())
    with open(damaged, "rb") as f:
        chunk = make_reader(f).get_summary().chunk_indexes[0]
    data[chunk.chunk_start_offset + chunk.chunk_length // 2] ^= 0xFF  # inside the first chunk: its CRC fails
    damaged.write_bytes(bytes(data))
    cut.write_bytes(cut.read_bytes()[: cut.stat().st_size // 2])
    with JobLock(running.parent):
        with pytest.warns(load.TruncatedLogWarning):
            ds = load_dir(runs, progress=False)
        by_path = {r.path: r for r in ds.runs}
        assert (
            by_path[damaged].status == "damaged"
            and by_path[cut].status == "truncated"
            and by_path[running].status == "running"
        )
        for log in (damaged, cut, running):
            assert not (log.parent / FOLDER).exists(), log
    assert (logs[3].parent / FOLDER).is_dir()  # the others were cached
    assert load_run(running).status == "complete" and (running.parent / FOLDER).is_dir()  # once its run is gone


def test_an_entry_for_a_changed_or_unreadable_cache_file_is_a_miss(runs):
    log = find_logs(runs)[0]
    first = load_run(log)
    files = Cache().files(log, TABLES)
    files["episodes"].write_bytes(b"not parquet")  # e.g. a disk filled while writing, before the rename
    assert Cache().lookup(log, log_key(log), TABLES) is None
    again = load_run(log)  # read from the log, the entry rewritten
    pd.testing.assert_frame_equal(again.tables["episodes"], first.tables["episodes"], check_exact=True)
    assert Cache().lookup(log, log_key(log), TABLES) is not None
    assert not Cache().store(
        log, "a key from before a change", first.metadata, first.end, first.tables
    )  # the log moved on


def _analyse(root: str, start, out) -> None:
    start.wait()  # both processes read and write at the same moment
    ds = load_dir(Path(root), progress=False, jobs=1)
    out.put(len(ds.runs))


@pytest.mark.slow
def test_two_concurrent_analyses_leave_one_valid_cache(runs, monkeypatch):
    direct = load_dir(runs, progress=False, cache=None)
    ctx = multiprocessing.get_context("fork")
    for _ in range(3):
        start, out = ctx.Barrier(2), ctx.Queue()
        procs = [ctx.Process(target=_analyse, args=(str(runs), start, out)) for _ in range(2)]
        for p in procs:
            p.start()
        for p in procs:
            p.join(120)
        assert [p.exitcode for p in procs] == [0, 0]
        assert [out.get(timeout=5), out.get(timeout=5)] == [len(direct.runs)] * 2
        files = _cache_files(runs)
        assert len(files) == len(direct.runs) * len(TABLES)  # one file per log and table: no temporary left
        assert all(not f.name.startswith(".") for f in files)
        with monkeypatch.context() as m:
            _logs_unread(m)
            _same_runs(direct, load_dir(runs, progress=False))
        for f in files:
            f.unlink()
