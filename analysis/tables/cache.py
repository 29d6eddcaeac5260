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

Integrity: each file's metadata also holds a SHA-256 digest over its table's values and the log's
metadata records (`table_digest`). A table edited in place (a value changed, its metadata kept) no
longer matches it: the entry is a miss, announced with one `CacheWarning`, and the log is read
instead. The threat is an accidental or naive edit (a notebook writing a table back), not an
adversary, who could recompute the digest; the log, with its CRCs and checks, stays the reference,
and `--verify` re-reads every log and compares it with its cache. The cache's folder and files must
be a real folder and regular files (opened with O_NOFOLLOW): a symlink, a FIFO or a device there is
a miss and is never written through. Temporary files of killed writes are removed by the next store.
"""

from __future__ import annotations

import functools
import hashlib
import importlib.util
import json
import os
import secrets
import stat
import struct
import warnings
from dataclasses import dataclass
from pathlib import Path

import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

FORMAT = "2"  # bump when the cache's layout changes in a way SOURCES does not show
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


class CacheWarning(UserWarning):
    """A cache entry that was not used although its key matched (edited in place, not a regular file)."""


def table_digest(frame: pd.DataFrame, metadata: dict, end: dict) -> str:
    """SHA-256 over a table's columns (names, dtypes, values) and the log's metadata records."""
    h = hashlib.sha256(json.dumps([metadata, end], sort_keys=True).encode())
    for name, col in frame.items():
        h.update(f"{name}:{col.dtype}".encode())
        if isinstance(col.dtype, pd.CategoricalDtype):  # the codes and the categories: not a str per row
            h.update(json.dumps([str(c) for c in col.cat.categories]).encode())
            h.update(col.cat.codes.to_numpy().tobytes())
            continue
        values = col.to_numpy()
        if values.dtype.kind in "biuf":
            h.update(values.tobytes())
        else:
            h.update(json.dumps([list(v) if isinstance(v, tuple) else str(v) for v in values]).encode())
    return h.hexdigest()


def _open_regular(file: Path):
    """The file opened for reading, refusing a symlink (O_NOFOLLOW) and anything not a regular file
    (a FIFO would block the read); OSError when refused."""
    fd = os.open(file, os.O_RDONLY | os.O_NOFOLLOW | os.O_NONBLOCK)
    if not stat.S_ISREG(os.fstat(fd).st_mode):
        os.close(fd)
        raise OSError(f"{file}: not a regular file")
    return os.fdopen(fd, "rb")


def _real_folder(folder: Path) -> bool:
    """A folder that is not a symlink (so the cache never reads or writes outside the run's folder)."""
    try:
        return stat.S_ISDIR(os.lstat(folder).st_mode)
    except OSError:
        return False


@dataclass(frozen=True)
class Hit:
    """A log's cached tables (the keys of `analysis.tables.load.TABLES` asked for) and metadata records."""

    metadata: dict[str, str]
    end: dict[str, str]
    tables: dict[str, pd.DataFrame]
    wall_s: float = float("nan")  # seconds from the log's first record to its last (its summary's)


@dataclass(frozen=True)
class Cache:
    """Where the cache lives: beside each log (folder None) or under one folder."""

    folder: Path | None = None
    verify: bool = False  # load_run reads the log even on a hit and compares (`report --verify`)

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
        files = self.files(log, tables)
        if files and not _real_folder(next(iter(files.values())).parent):
            return None
        frames, info = {}, None
        for table, file in files.items():
            try:
                with _open_regular(file) as f, pq.ParquetFile(f) as pf:
                    meta = json.loads(pf.schema_arrow.metadata[_META])
                    if meta["key"] != key:
                        return None
                    frames[table] = _from_arrow(pf.read(), meta["dtypes"][table])
                    digest = meta["digests"][table]
            except Exception:  # missing, half-written by a killed process, foreign: read the log instead
                return None
            if table_digest(frames[table], meta["metadata"], meta["end"]) != digest:
                warnings.warn(
                    f"{file}: cached table does not match its digest (edited in place?); {log} is read instead",
                    CacheWarning,
                    stacklevel=2,
                )
                return None
            info = meta
        if info is None:
            return None
        return Hit(info["metadata"], info["end"], frames, float(info.get("wall_s", "nan")))

    def store(
        self,
        log: Path,
        key: str | None,
        metadata: dict,
        end: dict,
        frames: dict[str, pd.DataFrame],
        wall_s: float = float("nan"),
    ) -> bool:
        """Write the tables (and the log's wall_s, which a cached read would otherwise take from the
        log's summary, the slowest part of it) if the log still has `key`; False when not written (the
        log changed while it was read, or the folder is not writable)."""
        if key is None or log_key(log) != key:
            return False
        dtypes = {t: {c: str(d) for c, d in f.dtypes.items()} for t, f in frames.items()}
        digests = {t: table_digest(f, metadata, end) for t, f in frames.items()}
        meta = json.dumps(
            {"key": key, "metadata": metadata, "end": end, "dtypes": dtypes, "digests": digests, "wall_s": repr(wall_s)}
        ).encode()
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
    if not _real_folder(file.parent):
        raise OSError(f"{file.parent}: not a folder (a symlink?); the cache is not written through it")
    _remove_stale(file)
    tmp = file.with_name(f".{file.name}.{os.getpid()}-{secrets.token_hex(4)}.tmp")
    try:
        fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW, 0o644)
        with os.fdopen(fd, "wb") as f:
            pq.write_table(table, f)
        if os.path.islink(file):  # replace a link itself, never what it points to
            os.unlink(file)
        os.replace(tmp, file)
    finally:
        tmp.unlink(missing_ok=True)


def _remove_stale(file: Path) -> None:
    """The temporary files of `file` left by writes whose process is gone (killed mid-write)."""
    for old in file.parent.glob(f".{file.name}.*.tmp"):
        pid = old.name.removeprefix(f".{file.name}.").split("-", 1)[0]
        if pid.isdigit() and not _alive(int(pid)):
            old.unlink(missing_ok=True)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True
