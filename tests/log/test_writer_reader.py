"""Writer and reader: round trip, truncation, exclusive open, foreign files."""

import pytest
from helpers import write_tiny_log
from mcap.reader import make_reader

from pbrl.log.reader import LogError, LogScan, is_complete, iter_log, read_metadata, scan_log
from pbrl.log.writer import RunLog


def test_round_trip(tmp_path):
    write_tiny_log(tmp_path / "a.mcap")
    scan = LogScan(tmp_path / "a.mcap")
    msgs = list(iter_log(tmp_path / "a.mcap", scan=scan))
    assert scan.complete and scan.counts == {"/episode": 12, "/generation": 3}
    ep = next(m for t, m, _ in msgs if t == "/episode")
    assert len(ep.observations) == 7 and ep.role == "child"
    assert read_metadata(tmp_path / "a.mcap") == {"task": "copy_memory"}
    assert is_complete(tmp_path / "a.mcap")


def test_truncated_log_yields_its_complete_chunks(tmp_path):
    write_tiny_log(tmp_path / "a.mcap")
    data = (tmp_path / "a.mcap").read_bytes()
    with open(tmp_path / "a.mcap", "rb") as f:
        chunks = make_reader(f).get_summary().chunk_indexes
    assert len(chunks) >= 3  # one per flush at least
    cut = chunks[1].chunk_start_offset + chunks[1].chunk_length // 2  # in the middle of the 2nd chunk
    (tmp_path / "b.mcap").write_bytes(data[:cut])
    scan = scan_log(tmp_path / "b.mcap")
    assert not scan.complete and scan.error
    assert scan.counts == {"/episode": 4, "/generation": 1}  # the first generation's chunk
    (tmp_path / "c.mcap").write_bytes(data[:-20])  # only the footer lost
    assert not scan_log(tmp_path / "c.mcap").complete
    assert not is_complete(tmp_path / "b.mcap")
    assert read_metadata(tmp_path / "b.mcap")["task"] == "copy_memory"


def test_writer_never_overwrites(tmp_path):
    (tmp_path / "a.mcap").write_bytes(b"keep")
    with pytest.raises(FileExistsError):
        RunLog(tmp_path / "a.mcap", {})
    assert (tmp_path / "a.mcap").read_bytes() == b"keep"


def test_not_mcap_is_an_error_naming_the_file(tmp_path):
    (tmp_path / "x.mcap").write_bytes(b"hello world, not mcap")
    with pytest.raises(LogError, match="x.mcap"):
        scan_log(tmp_path / "x.mcap")
    assert not is_complete(tmp_path / "x.mcap")


def test_rerun_mcap_check_accepts_a_finished_log_and_rejects_a_cut_one(tmp_path):
    import shutil
    import subprocess
    import sys
    from pathlib import Path

    rerun = shutil.which("rerun") or str(Path(sys.executable).with_name("rerun"))
    write_tiny_log(tmp_path / "a.mcap")
    ok = subprocess.run([rerun, "mcap", "check", str(tmp_path / "a.mcap")], capture_output=True, text=True)
    assert ok.returncode == 0, ok.stdout + ok.stderr
    data = (tmp_path / "a.mcap").read_bytes()
    (tmp_path / "b.mcap").write_bytes(data[: len(data) // 2])
    cut = subprocess.run([rerun, "mcap", "check", str(tmp_path / "b.mcap")], capture_output=True, text=True)
    assert cut.returncode == 1
