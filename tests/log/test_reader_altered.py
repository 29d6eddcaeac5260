"""Logs altered behind valid CRCs are refused by the reader: a retyped field (written with the mcap
library and by our own byte edits), and a pbrl log whose chunk or summary CRC is 0."""

from __future__ import annotations

import struct

import pytest
from alter import patch_chunks, retype, rewrite, zero_crc
from google.protobuf import descriptor_pb2
from helpers import compose_run, messages
from mcap.writer import Writer

from pbrl.log.reader import LogError, iter_log, scan_log, schema_mismatch, summary_problems
from pbrl.loop import run

F = descriptor_pb2.FieldDescriptorProto


@pytest.fixture(scope="module")
def logs(tmp_path_factory):
    """A short real run's log, zstd (as runs write it) and uncompressed (for byte edits)."""
    root = tmp_path_factory.mktemp("altered")
    for compression in ("zstd", "none"):
        run(
            compose_run(["budget.episodes=96", f"log.compression={compression}", "condition=true_return"]),
            root / compression,
        )
    return root


def test_the_untouched_logs_read_complete(logs):
    for name in ("zstd", "none"):
        scan, msgs = messages(logs / name / "log.mcap")
        assert scan.complete and not scan.damaged and len(msgs["/episode"]) == 3 * 40
        assert summary_problems(logs / name / "log.mcap") == ""


def test_retyped_with_the_mcap_library_names_file_field_and_types(logs, tmp_path):
    src = logs / "zstd" / "log.mcap"
    dst = rewrite(src, tmp_path / "log.mcap", schema_edit=retype("Episode", "true_return", F.TYPE_FLOAT))
    # Decoded by the file's own schema, every return would read as 0.0: the bytes are a double's.
    with pytest.raises(LogError) as err:
        list(iter_log(dst))
    text = str(err.value)
    assert (
        str(dst) in text and "/episode.true_return" in text and "is float in the file, double in pbrl's schema" in text
    )
    assert "/episode.true_return is float" in summary_problems(dst)  # what analysis.runs reads
    rewrite(src, tmp_path / "same.mcap")  # the same rewrite without the edit is a good log
    assert scan_log(tmp_path / "same.mcap").complete


@pytest.mark.parametrize(
    "field,kind,shown",
    [
        ("rewards", F.TYPE_DOUBLE, "repeated double"),
        ("steps", F.TYPE_UINT64, "uint64"),
        ("role", F.TYPE_BYTES, "bytes"),
    ],
)
def test_every_field_of_the_schema_is_checked(logs, tmp_path, field, kind, shown):
    dst = rewrite(logs / "zstd" / "log.mcap", tmp_path / "log.mcap", schema_edit=retype("Episode", field, kind))
    with pytest.raises(LogError, match=f"/episode.{field} is {shown} in the file"):
        scan_log(dst)


def test_retyped_by_byte_edits_behind_recomputed_crcs(logs, tmp_path):
    dst = tmp_path / "log.mcap"
    dst.write_bytes((logs / "none" / "log.mcap").read_bytes())
    double = (
        b"\x0a\x0btrue_return\x18\x0d\x20\x01\x28\x01"  # FieldDescriptorProto: name, number 13, optional, TYPE_DOUBLE
    )
    assert patch_chunks(dst, double, double[:-1] + b"\x02", count=100) >= 1  # TYPE_FLOAT, in every copy of the schema
    with pytest.raises(LogError, match=r"/episode\.true_return is float in the file, double"):
        list(iter_log(dst))


def test_schema_mismatch_is_generic_over_the_topics():
    from mcap.records import Schema

    from pbrl.log import schema

    for topic, (name, fields) in schema.TOPICS.items():
        cls = schema.MESSAGES[topic]
        files = descriptor_pb2.FileDescriptorSet()
        cls.DESCRIPTOR.file.CopyToProto(files.file.add())
        stored = Schema(id=1, name=cls.DESCRIPTOR.full_name, encoding="protobuf", data=files.SerializeToString())
        assert schema_mismatch(topic, stored) == ""
        last, kind = fields[-1]
        bad = retype(name, last, F.TYPE_STRING if kind != "string" else F.TYPE_INT32)(stored.name, stored.data)
        problem = schema_mismatch(topic, Schema(id=1, name=stored.name, encoding="protobuf", data=bad))
        assert f"{topic}.{last} is " in problem and f", {kind.replace('[]', '')}" in problem.replace("repeated ", "")


@pytest.mark.parametrize("what", ["chunk", "summary"])
def test_a_zero_crc_in_a_pbrl_log_is_altered(logs, tmp_path, what):
    dst = tmp_path / "log.mcap"
    dst.write_bytes((logs / "zstd" / "log.mcap").read_bytes())
    at = zero_crc(dst, what, index=1)
    scan = scan_log(dst)
    assert scan.damaged and scan.altered and not scan.complete
    assert "CRC field is 0" in scan.damage and "pbrl's writer never writes" in scan.damage
    if what == "chunk":
        assert f"chunk at byte {at}" in scan.damage
        assert scan.counts["/generation"] == 1  # read up to the chunk, as for any damage
    assert "CRC field is 0" in summary_problems(dst)


def test_a_zero_crc_in_another_writers_file_is_its_business(tmp_path):
    """mcap files without pbrl's metadata may leave CRCs out (the spec allows 0): not refused."""
    path = tmp_path / "other.mcap"
    with open(path, "wb") as f:
        w = Writer(f, enable_crcs=False)
        w.start()
        sid = w.register_schema("x", "jsonschema", b"{}")
        cid = w.register_channel("/x", "json", sid)
        w.add_message(cid, 0, b"{}", 0)
        w.finish()
    data = path.read_bytes()
    assert struct.unpack_from("<I", data, len(data) - 8 - 4)[0] == 0  # the summary CRC is 0 indeed
    with pytest.raises(LogError, match="no protobuf schema"):  # refused for what it is, not for its CRCs
        scan_log(path)
    assert summary_problems(path) == ""
