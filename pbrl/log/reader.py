"""Read a run's MCAP log in one pass, decoding with the schemas stored in the file, validating
every chunk's CRC and the file's structure as it goes.

A complete log ends with a footer. A log cut short (a killed run) is read up to its last
complete chunk and reported as truncated (`LogScan.error`). A log whose bytes are damaged (a chunk
that fails its CRC or does not decompress, an unknown record opcode, message indexes or summary
statistics that disagree with the chunks) is read up to the damage and reported as damaged
(`LogScan.damage` names the byte offset and the records lost); it is never `complete`. A file
that is not MCAP raises LogError naming it.

A log is also checked against pbrl's own schemas (`pbrl.log.schema.TOPICS`): a stored schema that
declares a field of a pbrl topic with another type, label or number raises LogError naming the
file, the field and both types (decoded by the file's schema, a double read as a float is 0.0). A
log written by pbrl (one with its `pbrl` metadata or sealed records) whose chunk or summary CRC is 0
(mcap: "not computed") is damaged and `LogScan.altered`: pbrl's writer always writes them, so a
zero there means the bytes were rewritten without them.
"""

from __future__ import annotations

import hashlib
import io
import json
import os
import struct
import zlib
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from google.protobuf import descriptor_pb2
from mcap.data_stream import ReadDataStream
from mcap.exceptions import McapError
from mcap.opcode import Opcode
from mcap.records import (
    AttachmentIndex,
    Channel,
    Chunk,
    ChunkIndex,
    DataEnd,
    Footer,
    Message,
    MessageIndex,
    Metadata,
    MetadataIndex,
    Schema,
    Statistics,
    SummaryOffset,
)
from mcap.stream_reader import StreamReader, get_chunk_data_stream
from mcap_protobuf.decoder import DecoderFactory

from pbrl.log import schema as pbrl_schema

MAGIC = b"\x89MCAP0\r\n"
_RECORD_LIMIT = 1 << 30
_SUMMARY_ONLY = (ChunkIndex, MetadataIndex, AttachmentIndex, Statistics, SummaryOffset)  # never in the data section
_READ_ERRORS = (McapError, EOFError, ValueError, OSError, KeyError, struct.error, MemoryError)


SEAL = "pbrl_sha256"  # a metadata record's digest of its other entries (metadata sit outside chunks: no CRC)


def seal(name: str, metadata: dict[str, str]) -> dict[str, str]:
    """Record `name`'s metadata with its digest added (over the name and the entries). pbrl's writer
    seals every record; readers check the digest and drop it. In a log with a sealed record, an
    unsealed one is damage (a damaged name or length field)."""
    return {**metadata, SEAL: _digest(name, metadata)}


def _digest(name: str, metadata: dict[str, str]) -> str:
    body = json.dumps([name, sorted((k, v) for k, v in metadata.items() if k != SEAL)], ensure_ascii=False)
    return hashlib.sha256(body.encode()).hexdigest()


def _unsealed(record: Metadata, offset: int) -> dict[str, str]:
    """The record's entries without the seal; damage if the seal does not match (unsealed: older logs)."""
    entries = dict(record.metadata)
    digest = entries.pop(SEAL, None)
    if digest is not None and digest != _digest(record.name, entries):
        raise _Damage(f"metadata record {record.name!r} at byte {offset} does not match its digest")
    return entries


class LogError(ValueError):
    """A file that cannot be read as a pbrl log; the message names it."""


class _Damage(Exception):
    """Bytes that are present but wrong."""


class _Altered(_Damage):
    """A pbrl log whose bytes were rewritten without the CRCs pbrl's writer always writes."""


_TYPE_NAMES = {v: k for k, v in descriptor_pb2.FieldDescriptorProto.Type.items()}


def _field_type(kind: int, repeated: bool) -> str:
    name = _TYPE_NAMES.get(kind, str(kind)).removeprefix("TYPE_").lower()
    return f"repeated {name}" if repeated else name


def schema_mismatch(topic: str, record: Schema | None) -> str:
    """ "" when a stored schema declares each of pbrl's fields of `topic` it holds with pbrl's type,
    label and number (`pbrl.log.schema.TOPICS`; fields it lacks are the log version's business);
    otherwise the first difference, naming the field and both types. Topics pbrl does not define: ""."""
    if topic not in pbrl_schema.TOPICS or record is None or record.encoding != "protobuf":
        return ""
    message, fields = pbrl_schema.TOPICS[topic]
    try:
        files = descriptor_pb2.FileDescriptorSet.FromString(record.data)
    except Exception as err:
        return f"{topic}: its stored schema does not parse ({type(err).__name__})"
    stored = None
    for file in files.file:
        for m in file.message_type:
            if f"{file.package}.{m.name}".lstrip(".") == record.name:
                stored = m
    if stored is None:
        return f"{topic}: its stored schema has no message {record.name!r}"
    have = {f.name: f for f in stored.field}
    for number, (name, kind) in enumerate(fields, start=1):
        f = have.get(name)
        if f is None:
            continue
        want = (pbrl_schema.PROTO_TYPES[kind], kind.endswith("[]"), number)
        got = (f.type, f.label == descriptor_pb2.FieldDescriptorProto.LABEL_REPEATED, f.number)
        if got[:2] != want[:2]:
            return f"{topic}.{name} is {_field_type(*got[:2])} in the file, {_field_type(*want[:2])} in pbrl's schema ({message})"
        if got[2] != want[2]:
            return f"{topic}.{name} is field number {got[2]} in the file, {want[2]} in pbrl's schema ({message})"
    return ""


@dataclass
class LogScan:
    """What one pass over a log found: its metadata, and whether it ended cleanly."""

    path: Path
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    counts: dict[str, int] = field(default_factory=dict)
    complete: bool = False
    error: str = ""  # why reading stopped early, for a truncated or damaged log
    damage: str = ""  # for a damaged log: where, why, and the records lost; never complete then
    altered: bool = False  # the damage is a pbrl log rewritten without its CRCs (a zero CRC)

    @property
    def damaged(self) -> bool:
        return bool(self.damage)


class _Records(StreamReader):
    """mcap's StreamReader (chunk records emitted whole, CRCs checked), refusing unknown opcodes
    (the spec says skip them, which would let a chunk with a flipped opcode vanish silently) and
    remembering where each record starts."""

    def __init__(self, f):
        super().__init__(f, emit_chunks=True, validate_crcs=True, record_size_limit=_RECORD_LIMIT)
        self.offset = 0  # byte offset of the record last read
        self.length = 0  # its length field

    def _read_record(self, opcode: int, length: int):
        self.offset, self.length = self._stream.count - 9, length
        if opcode == Opcode.MESSAGE_INDEX:  # one per channel per chunk, one entry per message: read in one go
            record = _message_index(self._stream.read(length))
        else:
            record = super()._read_record(opcode, length)
        if record is None:
            raise _Damage(f"unknown record opcode 0x{opcode:02x} at byte {self.offset}")
        used = self._stream.count - self.offset - 9
        if used != length and self.record_whole:  # the writer pads nothing: a field's length was damaged
            raise _Damage(
                f"{type(record).__name__} record at byte {self.offset}: its fields take {used} bytes, its length says {length}"
            )
        return record

    @property
    def record_whole(self) -> bool:
        """The last record's bytes were all there (so a failure inside it is damage, not a cut)."""
        return self._stream.count >= self.offset + 9 + self.length


_HEAD = struct.Struct("<BQ")  # a record's opcode and content length
_MESSAGE = struct.Struct("<HIQQ")  # a message's channel id, sequence, log time, publish time; its data follows
_INDEX_HEAD = struct.Struct("<HI")  # a message index's channel id and byte length of its (time, offset) pairs


def _message_index(content: bytes) -> MessageIndex:
    """MessageIndex.read's record from its content bytes, with struct instead of a read per field."""
    channel_id, size = _INDEX_HEAD.unpack_from(content)
    if _INDEX_HEAD.size + size != len(content) or size % 16:
        raise ValueError(f"message index of {len(content)} bytes says its entries take {size}")
    return MessageIndex(channel_id, list(struct.iter_unpack("<QQ", content[_INDEX_HEAD.size :])))


def _chunk_records(chunk: Chunk, require_crc: bool = False) -> list:
    """The Message, Schema and Channel records of a chunk, its CRC checked (what mcap's
    breakup_chunk(chunk, validate_crc=True) returns, from the same decompressed bytes, but message
    records are parsed with one struct call each: most of a log's read time was mcap's field-by-field parsing). Raises on
    anything else inside: pbrl writes nothing else there, so another opcode is damage.
    require_crc: a CRC field of 0 ("not computed", which mcap's check skips) is _Altered unless the data's CRC is 0."""
    stream, size = get_chunk_data_stream(chunk, validate_crc=True)  # mcap's decompression and CRC check
    if size != chunk.uncompressed_size:
        raise ValueError(f"chunk decompresses to {size} bytes, its header says {chunk.uncompressed_size}")
    data = stream.read(size)
    if require_crc and chunk.uncompressed_crc == 0 and zlib.crc32(data) != 0:
        raise _Altered("its CRC field is 0 (not computed), which pbrl's writer never writes")
    records, at, end = [], 0, len(data)
    while at < end:
        opcode, length = _HEAD.unpack_from(data, at)
        at += _HEAD.size
        if at + length > end:
            raise ValueError(f"record of {length} bytes runs past the chunk's end")
        if opcode == Opcode.MESSAGE:
            channel_id, sequence, log_time, publish_time = _MESSAGE.unpack_from(data, at)
            records.append(
                Message(channel_id, log_time, data[at + _MESSAGE.size : at + length], publish_time, sequence)
            )
        elif opcode in (Opcode.SCHEMA, Opcode.CHANNEL):
            content = ReadDataStream(io.BytesIO(data[at : at + length]))
            records.append((Schema if opcode == Opcode.SCHEMA else Channel).read(content))
            if content.count != length:
                raise ValueError(
                    f"{'schema' if opcode == Opcode.SCHEMA else 'channel'} record's fields take {content.count} bytes, its length says {length}"
                )
        else:
            raise ValueError(f"unknown record opcode 0x{opcode:02x} inside a chunk")
        at += length
    return records


def _check_tail(f, end: int) -> None:
    """A complete log ends with its footer's magic: bytes after it (appended, a second log) are damage."""
    size = os.fstat(f.fileno()).st_size
    if size > end:
        raise _Damage(trailing(size - end))


def trailing(n: int) -> str:
    """How every tool names bytes after a complete log."""
    return f"complete log followed by {n} bytes"


def tail_problem(f) -> str:
    """For a file that reaches a footer record, "" when the footer's magic is its last byte, else
    `trailing(n)`; found by walking the top-level records' lengths, without reading their contents."""
    size = os.fstat(f.fileno()).st_size
    at = len(MAGIC)
    while at + _HEAD.size <= size:
        f.seek(at)
        opcode, length = _HEAD.unpack(f.read(_HEAD.size))
        if opcode == Opcode.FOOTER:
            end = at + _HEAD.size + length + len(MAGIC)
            return trailing(size - end) if size > end else ""
        if not opcode or length > size:
            return ""  # not a record: the full read's business
        at += _HEAD.size + length
    return ""


def _ends_with_magic(f) -> bool:
    f.seek(0, 2)
    size = f.tell()
    if size < 2 * len(MAGIC):
        return False
    f.seek(size - len(MAGIC))
    ok = f.read(len(MAGIC)) == MAGIC
    f.seek(0)
    return ok


def _lost(counts: dict[int, int], channels: dict) -> str:
    names = {cid: topic for cid, (topic, _) in channels.items()}
    parts = [f"{n} {names.get(cid, f'channel {cid}')}" for cid, n in sorted(counts.items())]
    return ", ".join(parts) if parts else "records the file does not index"


def iter_log(
    path: Path, topics: set[str] | None = None, scan: LogScan | None = None, classes: dict[str, type] | None = None
) -> Iterator[tuple[str, Any, int]]:
    """Yield (topic, decoded protobuf message, log_time ns) in file order.

    Messages are decoded with the schemas stored in the file, or with `classes` (topic -> message
    class) where given.

    Fills `scan` (if given) as it goes: metadata, message counts per topic (all topics), and at the
    end whether the footer was reached. Truncation or damage ends the iteration quietly with
    scan.complete False (and scan.error, plus scan.damage for damage, saying why).
    """
    path = Path(path)
    scan = scan if scan is not None else LogScan(path)
    with open(path, "rb") as f:
        if f.read(len(MAGIC)) != MAGIC:
            raise LogError(f"{path}: not an MCAP file (bad magic)")
        whole_file = _ends_with_magic(f)  # a finished file: a read error in it is damage, not a cut
        one = _Pass(path, f, scan, topics, classes)
        try:
            for record in one.reader.records:
                yield from one.record(record)
            one.check_index()
            if one.footer:
                _check_tail(f, one.reader._stream.count)
            scan.complete = one.footer
        except _Damage as err:
            scan.damage, scan.altered = str(err), isinstance(err, _Altered)
        except LogError:
            raise
        except _READ_ERRORS as err:
            if whole_file or one.footer:
                scan.damage = f"{type(err).__name__}: {err} (in the record at byte {one.reader.offset})"
            else:
                scan.error = f"{type(err).__name__}: {err}"
        if scan.damage:
            scan.complete = False
            lost = []
            if scan.damage.startswith("chunk at byte") and " holds " not in scan.damage:
                lost.append(f"the damaged chunk held {_lost(_indexed_after(f, one.reader), one.channels)}")
            unread = _unread(f, one.channels, scan.counts) if whole_file else None
            lost.append(f"records not read: {unread}" if unread else "nothing after it was read")
            scan.damage = scan.error = f"damaged: {scan.damage}; {'; '.join(lost)}"


class _Pass:
    """One pass over a log's records (`iter_log`): the schemas and channels seen, the message counts
    of the chunk just read and of its message indexes, and the checks each record must pass."""

    def __init__(self, path: Path, f, scan: LogScan, topics: set[str] | None, classes: dict[str, type] | None):
        self.path, self.scan, self.topics, self.classes, self.f = path, scan, topics, classes, f
        self.factory = DecoderFactory()
        self.schemas: dict[int, Schema] = {}
        self.channels: dict[int, tuple[str, Callable[[bytes], Any]]] = {}
        self.reader = _Records(f)
        self.chunk_counts: dict[int, int] | None = None  # messages per channel of the chunk just read ...
        self.index_counts: dict[int, int] = {}  # ... and what the message indexes after it say
        self.chunk_at = 0
        self.total = 0
        self.footer = self.data_end = False
        self.sealed: list[tuple[str, int]] = []
        self.unsealed: list[tuple[str, int]] = []
        self.checked: dict[tuple[str, str, bytes], str] = {}  # (topic, schema name, schema data) -> schema_mismatch

    def by_pbrl(self) -> bool:
        """Written by pbrl's writer (its metadata come first), so every CRC field is set."""
        return bool(self.sealed) or "pbrl" in self.scan.metadata or "pbrl_labels" in self.scan.metadata

    def check_index(self) -> None:
        if self.chunk_counts is not None and self.index_counts != self.chunk_counts:
            raise _Damage(
                f"chunk at byte {self.chunk_at}: its message indexes list {_lost(self.index_counts, self.channels)} "
                f"but it holds {_lost(self.chunk_counts, self.channels)}"
            )
        self.chunk_counts = None

    def record(self, record) -> Iterator[tuple[str, Any, int]]:
        """Check one record of the file's sequence and yield the messages it holds."""
        offset = self.reader.offset
        if isinstance(record, MessageIndex):
            if self.chunk_counts is None:
                raise _Damage(f"message index without its chunk at byte {offset}")
            self.index_counts[record.channel_id] = len(record.records)
            return
        self.check_index()
        self.check_place(record, offset)
        if isinstance(record, Chunk):
            yield from self.chunk(record)
        elif isinstance(
            record, (Message, Schema, Channel)
        ):  # pbrl writes no messages outside chunks; other writers may
            yield from self.take((record,), {}, in_chunk=False)
        elif isinstance(record, Metadata):
            self.metadata(record, offset)
        elif isinstance(record, Statistics) and record.message_count != self.total:
            raise _Damage(
                f"the summary counts {record.message_count} messages but the chunks hold {self.total}: "
                f"{record.message_count - self.total} records lost"
            )
        elif isinstance(record, Footer):
            _check_summary(self.f, record, offset, self.by_pbrl())
            self.footer = True

    def check_place(self, record, offset: int) -> None:
        """Summary records only after the data section's end, data records only before it."""
        if isinstance(record, _SUMMARY_ONLY) and not self.data_end:
            raise _Damage(f"{type(record).__name__} record in the data section at byte {offset}")
        if isinstance(record, (Chunk, Message, Metadata)) and self.data_end:
            raise _Damage(f"{type(record).__name__} record after the data section at byte {offset}")
        if isinstance(record, DataEnd):
            self.data_end = True
        elif isinstance(record, MetadataIndex) and record.name not in self.scan.metadata:
            raise _Damage(
                f"the summary indexes a metadata record {record.name!r} at byte {record.offset} that was not read"
            )

    def chunk(self, record: Chunk) -> Iterator[tuple[str, Any, int]]:
        self.chunk_at, whole = self.reader.offset, self.reader.record_whole
        try:
            inner = _chunk_records(record, require_crc=self.by_pbrl())
        except _Altered as err:
            raise _Altered(f"chunk at byte {self.chunk_at}: {err}") from None
        except Exception as err:  # CRC mismatch, zstd/lz4 errors, a garbled record inside
            if not whole:
                raise  # a chunk cut short by a kill: truncation
            raise _Damage(f"chunk at byte {self.chunk_at}: {type(err).__name__}: {err}") from None
        self.chunk_counts, self.index_counts = {}, {}
        yield from self.take(inner, self.chunk_counts, in_chunk=True)

    def metadata(self, record: Metadata, offset: int) -> None:
        self.scan.metadata.setdefault(record.name, _unsealed(record, offset))
        (self.sealed if SEAL in record.metadata else self.unsealed).append((record.name, offset))
        if self.sealed and self.unsealed:
            name, at = self.unsealed[0]
            raise _Damage(f"metadata record {name!r} at byte {at} has no digest in a log whose records are sealed")

    def take(self, content, counts: dict[int, int], in_chunk: bool) -> Iterator[tuple[str, Any, int]]:
        """Message, Schema and Channel records, inside a chunk or not: count and yield the messages.
        A chunk's channel records replace earlier ones; the summary's repeat them and keep the first."""
        for rec in content:
            if isinstance(rec, Message):
                topic, decode = self.channels[rec.channel_id]
                counts[rec.channel_id] = counts.get(rec.channel_id, 0) + 1
                self.scan.counts[topic] = self.scan.counts.get(topic, 0) + 1
                self.total += 1
                if self.topics is None or topic in self.topics:
                    yield topic, decode(rec.data), rec.log_time
            elif isinstance(rec, Schema):
                self.schemas[rec.id] = rec
            elif isinstance(rec, Channel) and (in_chunk or rec.id not in self.channels):
                self.channel(rec)

    def channel(self, rec: Channel) -> None:
        stored = self.schemas.get(rec.schema_id)
        key = (rec.topic, stored.name, stored.data) if stored is not None else (rec.topic, "", b"")
        if key not in self.checked:
            self.checked[key] = schema_mismatch(rec.topic, stored)
        if self.checked[key]:
            raise LogError(f"{self.path}: schema mismatch: {self.checked[key]}")
        self.channels[rec.id] = (rec.topic, _decoder(self.path, rec, self.schemas, self.classes, self.factory))


def _unread(f, channels: dict, counts: dict[str, int]) -> str:
    """For a finished file, what its summary counts beyond what was read, per topic ('' if unknown)."""
    try:
        from mcap.reader import make_reader

        f.seek(0)
        summary = make_reader(f).get_summary()
        per_channel = summary.statistics.channel_message_counts
        topics = {cid: ch.topic for cid, ch in summary.channels.items()}
    except Exception:  # the summary is damaged too: nothing to count with
        return ""
    diff: dict[str, int] = {}
    for cid, n in per_channel.items():
        topic = topics.get(cid, f"channel {cid}")
        diff[topic] = diff.get(topic, 0) + n
    for topic, n in counts.items():
        diff[topic] = diff.get(topic, 0) - n
    return ", ".join(f"{n} {t}" for t, n in sorted(diff.items()) if n > 0)


def _check_summary(f, footer: Footer, footer_at: int, required: bool = False) -> None:
    """The summary section's CRC (the footer's summary_crc: summary start to the footer's own crc field).
    required (a pbrl log): no summary, or a CRC field of 0 over data whose CRC is not 0, is _Altered."""
    if footer.summary_start == 0:
        if required:
            raise _Altered("the footer points to no summary section, which pbrl's writer always writes")
        return
    if footer.summary_crc == 0 and not required:
        return
    here = f.tell()
    f.seek(footer.summary_start)
    data = f.read(footer_at + 1 + 8 + 8 + 8 - footer.summary_start)
    f.seek(here)
    if footer.summary_crc == 0 and zlib.crc32(data) != 0:
        raise _Altered("the summary's CRC field is 0 (not computed), which pbrl's writer never writes")
    if zlib.crc32(data) != footer.summary_crc:
        raise _Damage(f"the summary section (from byte {footer.summary_start}) fails its CRC check")


def _indexed_after(f, reader: _Records) -> dict[int, int]:
    """Messages per channel that the message indexes right after a damaged chunk list."""
    counts: dict[int, int] = {}
    try:
        f.seek(reader.offset + 9 + reader.length)
        while True:
            head = f.read(9)
            if len(head) < 9 or head[0] != 0x07:  # MessageIndex opcode
                break
            (length,) = struct.unpack("<Q", head[1:])
            body = f.read(length)
            (channel_id,) = struct.unpack("<H", body[:2])
            (array_len,) = struct.unpack("<I", body[2:6])
            counts[channel_id] = array_len // 16  # (log_time u64, offset u64) per message
    except (OSError, struct.error):
        pass
    return counts


def _decoder(path, channel: Channel, schemas, classes, factory):
    if classes is not None and channel.topic in classes:
        return classes[channel.topic].FromString
    decoder = factory.decoder_for(channel.message_encoding, schemas.get(channel.schema_id))
    if decoder is None:
        raise LogError(f"{path}: channel {channel.topic} has no protobuf schema")
    return decoder


def summary_problems(path: Path) -> str:
    """For a finished log, what its footer and summary section alone show to be wrong, without reading
    a chunk's data: the summary's CRC (0 in a pbrl log, or not matching), a chunk whose CRC field is 0
    (read from each chunk's header; such a chunk is decompressed to tell a real CRC of 0), a stored
    schema that retypes one of pbrl's fields. "" when none (or when there is no summary to read)."""
    from mcap.reader import make_reader

    path = Path(path)
    with open(path, "rb") as f:
        tail = tail_problem(f)
        if tail:
            return tail
        if not _ends_with_magic(f):
            return ""
        f.seek(-(len(MAGIC) + 1 + 8 + 20), 2)
        head = f.read(1 + 8 + 20)
        if head[0] != Opcode.FOOTER:
            return "the file does not end with a footer record"
        summary_start, _, summary_crc = struct.unpack("<QQI", head[9:])
        footer_at = f.tell() - len(head)
        pbrl = "pbrl" in _first_metadata_names(f)
        try:
            _check_summary(f, Footer(summary_start, 0, summary_crc), footer_at, pbrl)
        except _Damage as err:
            return str(err)
        f.seek(0)
        try:
            summary = make_reader(f).get_summary()
        except Exception as err:
            return f"the summary section does not parse ({type(err).__name__}: {err})"
        if summary is None:
            return ""
        for channel in summary.channels.values():
            problem = schema_mismatch(channel.topic, summary.schemas.get(channel.schema_id))
            if problem:
                return f"schema mismatch: {problem}"
        if pbrl:
            for index in summary.chunk_indexes:
                f.seek(index.chunk_start_offset + 1 + 8 + 8 + 8 + 8)
                (crc,) = struct.unpack("<I", f.read(4))
                if crc == 0:
                    f.seek(index.chunk_start_offset + 1 + 8)
                    try:
                        _chunk_records(
                            Chunk.read(ReadDataStream(io.BytesIO(f.read(index.chunk_length - 9)))), require_crc=True
                        )
                    except _Altered as err:
                        return f"chunk at byte {index.chunk_start_offset}: {err}"
                    except Exception:
                        pass  # anything else is the full read's business (--verify)
    return ""


def _first_metadata_names(f) -> set[str]:
    """Names of the metadata records before the first chunk or message (where pbrl writes its own)."""
    names = set()
    f.seek(0)
    try:
        for record in _Records(f).records:
            if isinstance(record, Metadata):
                names.add(record.name)
            if isinstance(record, (Chunk, Message, DataEnd)):
                break
    except (*_READ_ERRORS, _Damage):
        pass
    return names


def scan_log(path: Path) -> LogScan:
    """Metadata, per-topic counts and completeness, without decoding any message."""
    scan = LogScan(Path(path))
    for _ in iter_log(path, topics=set(), scan=scan):
        pass
    return scan


def is_complete(path: Path) -> bool:
    """True for a log whose run did its whole budget (footer and pbrl_end status `complete`)."""
    try:
        scan = scan_log(path)
    except LogError:
        return False
    return scan.complete and scan.metadata.get("pbrl_end", {}).get("status") == "complete"


def read_metadata(path: Path) -> dict[str, str]:
    """The `pbrl` metadata record. It is written before any message, so even a truncated log has it."""
    with open(path, "rb") as f:
        if f.read(len(MAGIC)) != MAGIC:
            raise LogError(f"{path}: not an MCAP file (bad magic)")
        f.seek(0)
        try:
            for record in _Records(f).records:
                if isinstance(record, Metadata) and record.name == "pbrl":
                    return _unsealed(record, 0)
                if isinstance(record, (Chunk, Message, DataEnd)):
                    break
        except (*_READ_ERRORS, _Damage) as err:
            raise LogError(f"{path}: unreadable before its metadata ({err})") from err
    raise LogError(f"{path}: no pbrl metadata record; not a pbrl log")
