"""A per-log cache of the tables `analysis.tables.load.load_run` derives from a log, as Parquet files, so
that a second analysis of the same logs skips reading them. The log stays the single source of
truth: the cache is derived, never required, and may be deleted at any time.

Where: beside each log, `<log's folder>/.pbrl-cache/<log name>.<table>.parquet` (one file per table
of `analysis.tables.load.TABLES`: the records' scalar fields, no per-step arrays), or under one folder
given as `Cache(folder)` (`--cache-dir`): `<folder>/<digest of the log's absolute path>/...`.

Key (`log_key`), computed from the log at every use: SHA-256 of FORMAT, the source of the modules
that read and derive the tables (SOURCES) and the pandas and pyarrow versions, the log's size and
modification time, its footer and whole summary section (every chunk's offset, length and time
range; behind the summary CRC), every chunk's header (its length and the CRC of its records) and
its metadata records (`pbrl`, and `pbrl_end` with its seal). A log without a footer (being written,
or cut short) has no key and is never cached.

Stored (`Cache.store`) only for a log that the reader found complete (footer reached), undamaged,
closed with `pbrl_end`, not held by a live run, and whose key did not change while it was read.
Each file is written under a temporary name in the same folder and renamed into place
(`os.replace`), with the key and the log's metadata in its Parquet key-value metadata; a file is
used only when its key is the log's current one, so two analyses writing at once leave one valid
file per table, and an unreadable or foreign file is a miss, never an error.
"""

from __future__ import annotations

import functools
import hashlib
import importlib.util
import json
import os
import secrets
import struct
from dataclasses import dataclass
from pathlib import Path

import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

FORMAT = "1"  # bump when the cache's layout changes in a way SOURCES does not show
SOURCES = (
    "analysis.tables.load",
    "analysis.tables.cache",
    "pbrl.log.reader",
    "pbrl.log.schema",
)  # what derives the tables
FOLDER = ".pbrl-cache"
_MAGIC = b"\x89MCAP0\r\n"
_FOOTER = struct.Struct("<BQQQI")  # opcode 0x02, length, summary_start, summary_offset_start, summary_crc
_RECORD = struct.Struct("<BQ")  # a record's opcode and content length
_CHUNK_HEAD = 37  # opcode, length, message start and end time, uncompressed size, uncompressed CRC
_CHUNK_INDEX, _METADATA_INDEX = 0x08, 0x0D
_META = b"pbrl_cache"  # Parquet key-value metadata entry: {"key", "metadata", "end", "dtypes"}


@functools.cache
def _code_digest() -> bytes:
    h = hashlib.sha256(f"{FORMAT} pandas {pd.__version__} pyarrow {pa.__version__}".encode())
    for name in SOURCES:
        origin = importlib.util.find_spec(name).origin
        h.update(name.encode() + Path(origin).read_bytes())
    return h.digest()


def log_key(path: Path) -> str | None:
    """The log's cache key (hex), or None when it has no footer or its summary cannot be walked."""
    try:
        with open(path, "rb") as f:
            st = os.fstat(f.fileno())
            return _key(f.fileno(), st.st_size, st.st_mtime_ns)
    except (OSError, struct.error, ValueError):
        return None


def _key(fd: int, size: int, mtime_ns: int) -> str | None:
    tail_at = size - _FOOTER.size - len(_MAGIC)
    if tail_at < len(_MAGIC):
        return None
    tail = os.pread(fd, _FOOTER.size + len(_MAGIC), tail_at)
    opcode, length, summary_start, _, summary_crc = _FOOTER.unpack_from(tail)
    if tail[_FOOTER.size :] != _MAGIC or opcode != 0x02 or length != 20 or not 0 < summary_start < tail_at:
        return None  # no footer (a log being written or cut short), or no summary to key it by
    h = hashlib.sha256(_code_digest())
    h.update(struct.pack("<QQ", size, mtime_ns))
    summary = os.pread(fd, tail_at - summary_start, summary_start)
    h.update(summary + tail)
    at = 0
    while at < len(summary):
        opcode, length = _RECORD.unpack_from(summary, at)
        body = at + _RECORD.size
        if opcode == _CHUNK_INDEX:  # message start, end time, then the chunk's offset
            (offset,) = struct.unpack_from("<Q", summary, body + 16)
            h.update(os.pread(fd, _CHUNK_HEAD, offset))
        elif opcode == _METADATA_INDEX:  # the record's offset and length
            offset, record_length = struct.unpack_from("<QQ", summary, body)
            h.update(os.pread(fd, min(record_length, 1 << 24), offset))
        at = body + length
    return h.hexdigest()


@dataclass(frozen=True)
class Hit:
    """A log's cached tables (the keys of `analysis.tables.load.TABLES` asked for) and metadata records."""

    metadata: dict[str, str]
    end: dict[str, str]
    tables: dict[str, pd.DataFrame]


@dataclass(frozen=True)
class Cache:
    """Where the cache lives: beside each log (folder None) or under one folder."""

    folder: Path | None = None

    def files(self, log: Path, tables) -> dict[str, Path]:
        log = Path(log)
        if self.folder is None:
            where = log.parent / FOLDER
        else:
            where = Path(self.folder) / hashlib.sha256(str(log.resolve()).encode()).hexdigest()[:24]
        return {t: where / f"{log.name}.{t}.parquet" for t in tables}

    def lookup(self, log: Path, key: str | None, tables) -> Hit | None:
        """The tables cached under `key`, or None when any is missing, stale or unreadable."""
        if key is None:
            return None
        frames, info = {}, None
        for table, file in self.files(log, tables).items():
            try:
                with pq.ParquetFile(file) as pf:
                    meta = json.loads(pf.schema_arrow.metadata[_META])
                    if meta["key"] != key:
                        return None
                    frames[table] = _from_arrow(pf.read(), meta["dtypes"][table])
            except Exception:  # missing, half-written by a killed process, foreign: read the log instead
                return None
            info = meta
        if info is None:
            return None
        return Hit(info["metadata"], info["end"], frames)

    def store(self, log: Path, key: str | None, metadata: dict, end: dict, frames: dict[str, pd.DataFrame]) -> bool:
        """Write the tables if the log still has `key`; False when not written (the log changed while
        it was read, or the folder is not writable)."""
        if key is None or log_key(log) != key:
            return False
        dtypes = {t: {c: str(d) for c, d in f.dtypes.items()} for t, f in frames.items()}
        meta = json.dumps({"key": key, "metadata": metadata, "end": end, "dtypes": dtypes}).encode()
        try:
            for table, file in self.files(log, frames).items():
                _write_atomic(_to_arrow(frames[table]).replace_schema_metadata({_META: meta}), file)
        except (OSError, pa.ArrowException):  # a read-only folder, a full disk: the analysis goes on without
            return False
        return True


def _to_arrow(frame: pd.DataFrame) -> pa.Table:
    """Column by column, values as they are (NaN stays NaN, not null; object columns hold strings,
    or tuples of numbers: a ranking's lists, stored as Arrow lists)."""
    return pa.table({c: _column(col) for c, col in frame.items()})


def _column(col: pd.Series) -> pa.Array:
    if col.dtype == "category":
        return pa.array(col)
    if col.dtype == object and any(isinstance(v, tuple) for v in col):
        return pa.array([list(v) for v in col])
    return pa.array(col.to_numpy(), type=pa.string() if col.dtype == object else None)


def _from_arrow(table: pa.Table, dtypes: dict[str, str]) -> pd.DataFrame:
    """The frame `_to_arrow` was given, with its pandas dtypes (`dtypes`: column -> str(dtype))."""
    columns = {}
    for name, dtype in dtypes.items():
        col = table.column(name)
        if dtype == "category":
            columns[name] = col.to_pandas()
        elif pa.types.is_list(col.type):  # tuples, as they were
            columns[name] = pd.Series([tuple(v) for v in col.to_pylist()], dtype=object)
        else:  # numpy: int64, float64 and bool as stored; strings as Python str objects
            columns[name] = col.to_numpy(zero_copy_only=False)
    frame = pd.DataFrame(columns)
    return frame.astype({c: d for c, d in dtypes.items() if str(frame[c].dtype) != d})


def _write_atomic(table: pa.Table, file: Path) -> None:
    """Write under a temporary name in the same folder, then rename onto `file` (atomic on POSIX)."""
    file.parent.mkdir(parents=True, exist_ok=True)
    tmp = file.with_name(f".{file.name}.{os.getpid()}-{secrets.token_hex(4)}.tmp")
    try:
        pq.write_table(table, tmp)
        os.replace(tmp, file)
    finally:
        tmp.unlink(missing_ok=True)
