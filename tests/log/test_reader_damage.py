"""Damaged bytes in a log are detected and named, never read as complete data."""

import numpy as np
import pytest
from helpers import write_tiny_log
from mcap.reader import make_reader

from pbrl.log.reader import is_complete, iter_log, scan_log


@pytest.fixture
def log(tmp_path):
    path = tmp_path / "log.mcap"
    write_tiny_log(path, generations=4)
    with open(path, "rb") as f:
        chunks = make_reader(f).get_summary().chunk_indexes
    return path, chunks


def _flip(path, offset, mask=0x01):
    data = bytearray(path.read_bytes())
    data[offset] ^= mask
    path.write_bytes(bytes(data))


def test_intact_log_is_complete(log):
    path, chunks = log
    scan = scan_log(path)
    assert scan.complete and not scan.damaged and scan.counts == {"/episode": 16, "/generation": 4}
    assert len(chunks) == 4


def test_flipped_bit_in_a_chunk_is_named_with_its_records(log):
    path, chunks = log
    c = chunks[2]
    _flip(path, c.chunk_start_offset + c.chunk_length - 5)  # inside the compressed data
    scan = scan_log(path)
    assert not scan.complete and not is_complete(path)
    assert f"chunk at byte {c.chunk_start_offset}" in scan.damage
    assert "held 4 /episode, 1 /generation" in scan.damage  # what the damaged chunk cost
    assert "records not read: 8 /episode, 2 /generation" in scan.damage  # it and everything after it
    assert scan.counts == {"/episode": 8, "/generation": 2}  # what precedes the damage
    assert len([m for m in iter_log(path)]) == 10


def test_flipped_chunk_opcode_is_damage_not_a_skipped_record(log):
    path, chunks = log
    _flip(path, chunks[1].chunk_start_offset, 0x80)  # opcode 0x06 -> 0x86, which readers would skip
    scan = scan_log(path)
    assert not scan.complete and f"unknown record opcode 0x86 at byte {chunks[1].chunk_start_offset}" in scan.damage
    assert scan.counts == {"/episode": 4, "/generation": 1}


@pytest.mark.parametrize("opcode", [0x07, 0x0C, 0x05])  # message index, metadata, message: known but wrong
def test_chunk_opcode_turned_into_another_known_one_is_damage(log, opcode):
    path, chunks = log
    data = bytearray(path.read_bytes())
    data[chunks[1].chunk_start_offset] = opcode
    path.write_bytes(bytes(data))
    scan = scan_log(path)
    assert not scan.complete and scan.damage


def test_truncated_footer_is_named_and_not_complete(log):
    path, _ = log
    data = path.read_bytes()
    path.write_bytes(data[:-12])  # the trailing magic and part of the footer
    scan = scan_log(path)
    assert not scan.complete and not is_complete(path) and scan.error
    assert scan.counts == {"/episode": 16, "/generation": 4}


def test_cut_in_a_chunk_is_truncation_not_damage(log):
    path, chunks = log
    data = path.read_bytes()
    path.write_bytes(data[: chunks[2].chunk_start_offset + 30])
    scan = scan_log(path)
    assert not scan.complete and scan.error and not scan.damaged
    assert scan.counts == {"/episode": 8, "/generation": 2}


@pytest.mark.slow
def test_no_flipped_bit_passes_as_different_data(log, tmp_path):
    """Any single-bit flip is either detected (never complete) or changes nothing that is read."""
    path, _ = log
    good = path.read_bytes()

    def read(p):
        scan = scan_log(p)
        return scan, [(t, m.SerializeToString()) for t, m, _ in iter_log(p)]

    ref_scan, ref = read(path)
    rng = np.random.default_rng(1)
    bad = tmp_path / "bad.mcap"
    detected = 0
    for pos in rng.choice(len(good), size=400, replace=False):
        data = bytearray(good)
        data[pos] ^= 1 << int(rng.integers(8))
        bad.write_bytes(bytes(data))
        try:
            scan, msgs = read(bad)
        except Exception:
            detected += 1
            continue
        if scan.complete:
            assert msgs == ref and scan.metadata == ref_scan.metadata, f"flip at byte {pos} passed as data"
        else:
            detected += 1
    assert detected > 200  # most bytes matter; the rest (timestamps in chunk headers, index offsets) are not read
