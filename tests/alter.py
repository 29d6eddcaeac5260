"""Ways to alter a pbrl log behind valid CRCs, as an adversary (or a careless tool) would.

rewrite          rewrite a log with the mcap library (every CRC computed by it): the same metadata
                 (seals intact, or resealed after an edit), with an edited schema and/or messages
retype           a FileDescriptorSet edit: one field of one message declared with another type
set_field        a message edit: decode, set a field, encode again
patch_chunks     own byte edits in an uncompressed log (`log.compression=none`): replace bytes in
                 the chunks' data (same length), then recompute each chunk's CRC and the summary's
zero_crc         set a chunk's CRC field, or the summary's, to 0 ("not computed")
"""

from __future__ import annotations

import struct
import zlib
from collections.abc import Callable
from pathlib import Path

from google.protobuf import descriptor_pb2
from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer

from pbrl.log import schema
from pbrl.log.reader import SEAL, seal

MAGIC = b"\x89MCAP0\r\n"
CHUNK, FOOTER = 0x06, 0x02


def rewrite(
    src: Path,
    dst: Path,
    schema_edit: Callable[[str, bytes], bytes] | None = None,
    message_edit: Callable[[str, bytes], bytes] | None = None,
    metadata_edit: Callable[[dict], dict] | None = None,
) -> Path:
    """dst: src's metadata, schemas, channels and messages through mcap's own Writer (valid CRCs),
    schema data passed through schema_edit(name, data), message data through message_edit(topic, data),
    and the `pbrl` metadata (without its seal) through metadata_edit(entries), sealed again as pbrl would."""
    with open(src, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        metadata = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
        messages = [(channel.topic, m) for _, channel, m in reader.iter_messages(log_time_order=False)]
    with open(dst, "wb") as out:
        w = Writer(out, compression=CompressionType.ZSTD)
        w.start()
        pbrl = metadata["pbrl"]
        if metadata_edit is not None:
            entries = metadata_edit({k: v for k, v in pbrl.items() if k != SEAL})
            pbrl = seal("pbrl", entries)
        w.add_metadata("pbrl", pbrl)
        schema_ids = {}
        for sid, s in summary.schemas.items():
            data = schema_edit(s.name, s.data) if schema_edit else s.data
            schema_ids[sid] = w.register_schema(s.name, s.encoding, data)
        channel_ids = {}
        for cid, c in summary.channels.items():
            channel_ids[cid] = w.register_channel(c.topic, c.message_encoding, schema_ids[c.schema_id])
        ids = {c.topic: channel_ids[cid] for cid, c in summary.channels.items()}
        for topic, m in messages:
            data = message_edit(topic, m.data) if message_edit else m.data
            w.add_message(ids[topic], m.log_time, data, m.publish_time, m.sequence)
        if "pbrl_end" in metadata:
            w.add_metadata("pbrl_end", metadata["pbrl_end"])
        w.finish()
    return dst


def retype(message: str, field: str, kind: int) -> Callable[[str, bytes], bytes]:
    """A schema_edit declaring `field` of `message` (e.g. "Episode") as FieldDescriptorProto type `kind`."""

    def edit(name: str, data: bytes) -> bytes:
        files = descriptor_pb2.FileDescriptorSet.FromString(data)
        for file in files.file:
            for m in file.message_type:
                if m.name == message:
                    for f in m.field:
                        if f.name == field:
                            f.type = kind
        return files.SerializeToString()

    return edit


def set_fields(
    topic: str, values: dict, where: Callable | None = None, nth: int = 0, times: int = 1
) -> Callable[[str, bytes], bytes]:
    """A message_edit setting `values` (a list field replaced whole) on `times` messages of `topic`
    for which where(msg) holds, from the nth of them on (0: the first)."""
    seen = [0]

    def edit(t: str, data: bytes) -> bytes:
        if t != topic:
            return data
        msg = schema.MESSAGES[topic].FromString(data)
        if where is not None and not where(msg):
            return data
        seen[0] += 1
        if not nth < seen[0] <= nth + times:
            return data
        for name, value in values.items():
            if isinstance(value, list):
                msg.ClearField(name)
                getattr(msg, name).extend(value)
            else:
                setattr(msg, name, value)
        return msg.SerializeToString()

    return edit


def _records(data: bytes):
    """(offset, opcode, length) of each top-level record after the magic."""
    at = len(MAGIC)
    while at + 9 <= len(data) - len(MAGIC):
        opcode, length = struct.unpack_from("<BQ", data, at)
        yield at, opcode, length
        at += 9 + length


def recompute_crcs(data: bytearray) -> bytearray:
    """Every uncompressed chunk's CRC and the summary CRC, recomputed over the (edited) bytes."""
    for at, opcode, _ in list(_records(bytes(data))):
        if opcode == CHUNK:
            body = at + 9
            size, crc = struct.unpack_from("<QI", data, body + 16)
            (comp_len,) = struct.unpack_from("<I", data, body + 28)
            comp = bytes(data[body + 32 : body + 32 + comp_len]).decode()
            assert comp == "", "patch_chunks needs an uncompressed log (log.compression=none)"
            (rec_len,) = struct.unpack_from("<Q", data, body + 32 + comp_len)
            records = bytes(data[body + 40 + comp_len : body + 40 + comp_len + rec_len])
            struct.pack_into("<I", data, body + 24, zlib.crc32(records))
    footer = len(data) - len(MAGIC) - 29
    assert data[footer] == FOOTER
    summary_start, _, _ = struct.unpack_from("<QQI", data, footer + 9)
    if summary_start:
        struct.pack_into("<I", data, footer + 9 + 16, zlib.crc32(bytes(data[summary_start : footer + 9 + 16])))
    return data


def patch_chunks(path: Path, old: bytes, new: bytes, count: int = 1) -> int:
    """Replace the first `count` occurrences of `old` by `new` (same length) anywhere in the file, then
    recompute the CRCs; returns how many were replaced."""
    assert len(old) == len(new)
    data = bytearray(Path(path).read_bytes())
    done, at = 0, 0
    while done < count and (at := data.find(old, at)) >= 0:
        data[at : at + len(old)] = new
        done += 1
        at += len(old)
    Path(path).write_bytes(bytes(recompute_crcs(data)))
    return done


def zero_crc(path: Path, what: str, index: int = 0) -> int:
    """Set the CRC field of the index-th chunk (what="chunk") or of the summary ("summary") to 0;
    returns the byte offset of the record changed."""
    data = bytearray(Path(path).read_bytes())
    if what == "summary":
        footer = len(data) - len(MAGIC) - 29
        struct.pack_into("<I", data, footer + 9 + 16, 0)
        at = footer
    else:
        at = [a for a, opcode, _ in _records(bytes(data)) if opcode == CHUNK][index]
        struct.pack_into("<I", data, at + 9 + 24, 0)
    Path(path).write_bytes(bytes(data))
    return at
