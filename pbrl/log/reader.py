"""Read a run's MCAP log in one pass, decoding with the schemas stored in the file.

A complete log ends with a footer. A log cut short (a killed run) is read up to its last
complete chunk and reported as truncated; a file that is not MCAP raises LogError naming it.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterator

from mcap.exceptions import McapError
from mcap.records import Channel, DataEnd, Footer, Message, Metadata, Schema
from mcap.stream_reader import StreamReader
from mcap_protobuf.decoder import DecoderFactory

MAGIC = b"\x89MCAP0\r\n"


class LogError(ValueError):
    """A file that cannot be read as a pbrl log; the message names it."""


@dataclass
class LogScan:
    """What one pass over a log found: its metadata, and whether it ended cleanly."""

    path: Path
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    counts: dict[str, int] = field(default_factory=dict)
    complete: bool = False
    error: str = ""  # why reading stopped early, for a truncated log


def iter_log(
    path: Path, topics: set[str] | None = None, scan: LogScan | None = None, classes: dict[str, type] | None = None
) -> Iterator[tuple[str, Any, int]]:
    """Yield (topic, decoded protobuf message, log_time ns) in file order.

    Messages are decoded with the schemas stored in the file, or with `classes` (topic -> message
    class) where given.

    Fills `scan` (if given) as it goes: metadata, message counts per topic (all topics), and at the end
    whether the footer was reached. Truncation ends the iteration quietly with scan.complete False.
    """
    path = Path(path)
    scan = scan if scan is not None else LogScan(path)
    with open(path, "rb") as f:
        if f.read(len(MAGIC)) != MAGIC:
            raise LogError(f"{path}: not an MCAP file (bad magic)")
        f.seek(0)
        factory = DecoderFactory()
        schemas: dict[int, Schema] = {}
        channels: dict[int, tuple[str, Callable[[bytes], Any]]] = {}
        records = StreamReader(f, record_size_limit=1 << 30).records
        while True:
            try:
                record = next(records)
            except StopIteration:
                break
            except (McapError, EOFError, ValueError, OSError, KeyError, struct.error) as err:
                scan.error = f"{type(err).__name__}: {err}"
                return
            if isinstance(record, Message):
                topic, decode = channels[record.channel_id]
                scan.counts[topic] = scan.counts.get(topic, 0) + 1
                if topics is None or topic in topics:
                    yield topic, decode(record.data), record.log_time
            elif isinstance(record, Schema):
                schemas[record.id] = record
            elif isinstance(record, Channel):
                if classes is not None and record.topic in classes:
                    decoder = classes[record.topic].FromString
                else:
                    decoder = factory.decoder_for(record.message_encoding, schemas.get(record.schema_id))
                if decoder is None:
                    raise LogError(f"{path}: channel {record.topic} has no protobuf schema")
                channels[record.id] = (record.topic, decoder)
            elif isinstance(record, Metadata):
                scan.metadata[record.name] = dict(record.metadata)
            elif isinstance(record, Footer):
                scan.complete = True
                return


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
            for record in StreamReader(f, record_size_limit=1 << 30).records:
                if isinstance(record, Metadata) and record.name == "pbrl":
                    return dict(record.metadata)
                if isinstance(record, (Message, DataEnd)):
                    break
        except (McapError, EOFError, ValueError, OSError, struct.error) as err:
            raise LogError(f"{path}: unreadable before its metadata ({err})") from err
    raise LogError(f"{path}: no pbrl metadata record; not a pbrl log")
