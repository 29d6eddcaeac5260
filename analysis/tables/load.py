"""Find pbrl logs and load them into pandas DataFrames, one row per logged record.

Tables (names are the keys of `TABLES`), each with the run-identity columns `IDENTITY` in front:
    episodes     /episode    scalar fields; `observations` (steps, obs_dim), `actions`
                             (steps, act_dim), `rewards` (steps,), `final_observation` (obs_dim,;
                             None before schema version 3) float32 arrays only on request
    preferences  /preference
    models       /model      one row per model round
    generations  /generation
    rankings     /ranking    query.k > 2: one row per ranking query, its lists as tuples

Only the scalar fields are read from each decoded protobuf message (`operator.attrgetter`); array
fields are left in the message unless asked for, which is what keeps a 100k-episode log in seconds.

A truncated log (a killed run) is read up to its last complete chunk and announced with one
`TruncatedLogWarning` naming the file and the number of records recovered. A file that cannot be a
pbrl log raises `LogError` naming it; `analysis.tables.dataset.load_dir` collects those as `BadLog` and goes on. So does an
altered log, whose records cannot be trusted anywhere: a stored schema that retypes a field (the
reader's check against `pbrl.log.schema`), a pbrl log whose chunk or summary CRC is 0, an episode
whose stored `true_return` is not the float64 sum of its stored rewards (`analysis.tables.check.returns`), or a
seed outside int64.
"""

from __future__ import annotations

import json
import operator
import sys
import warnings
from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd
from mcap.reader import make_reader

from analysis.tables import check
from analysis.tables.cache import Cache, CacheWarning, log_key
from pbrl.job.lock import lock_holder
from pbrl.log import schema
from pbrl.log.reader import LogError, LogScan, iter_log, read_metadata
from pbrl.models import model_input

LOG_NAME = "log.mcap"
IDENTITY = ("run", "task", "condition", "group", "seed", "kernel_size", "history")  # group: analysis.tables.groups
TABLES = {
    "episodes": "/episode",
    "preferences": "/preference",
    "models": "/model",
    "generations": "/generation",
    "rankings": "/ranking",  # query.k > 2: one row per ranking query (its lists as tuples)
}
ARRAY_TOPICS = ("/episode",)  # whose list fields are per-step arrays: read only on request, never cached


class TruncatedLogWarning(UserWarning):
    """A log without its end (a killed run); its complete chunks were read."""


@contextmanager
def warning_lines() -> Iterator[None]:
    """For the commands: each TruncatedLogWarning printed once, as one `warning: ...` line on stderr."""
    with warnings.catch_warnings():
        warnings.simplefilter("always", TruncatedLogWarning)
        warnings.simplefilter("always", CacheWarning)
        show = warnings.showwarning

        def line(message, category, filename, lineno, file=None, text=None):
            if issubclass(category, (TruncatedLogWarning, CacheWarning)):
                print(f"warning: {message}", file=sys.stderr)
            else:
                show(message, category, filename, lineno, file, text)

        warnings.showwarning = line
        yield


_DTYPES = {
    "uint64": "int64",
    "int64": "int64",
    "uint32": "int64",
    "double": "float64",
    "string": "object",
    "bool": "bool",
}


def scalar_fields(topic: str) -> list[str]:
    """The non-array fields of a topic, in schema order."""
    return [name for name, kind in schema.TOPICS[topic][1] if not kind.endswith("[]")]


def scalar_dtypes(topic: str) -> dict[str, str]:
    """pandas dtype of each scalar field (so that an empty table has the same dtypes as a full one)."""
    return {name: _DTYPES[kind] for name, kind in schema.TOPICS[topic][1] if not kind.endswith("[]")}


def list_fields(topic: str) -> list[str]:
    """The repeated fields a topic's table holds (as tuples): none for ARRAY_TOPICS, whose arrays are
    read only on request."""
    if topic in ARRAY_TOPICS:
        return []
    return [name for name, kind in schema.TOPICS[topic][1] if kind.endswith("[]")]


def table_fields(topic: str) -> list[str]:
    """The columns of a topic's table (after IDENTITY), in schema order: its scalar and list fields."""
    keep = set(scalar_fields(topic)) | set(list_fields(topic))
    return [name for name, _ in schema.TOPICS[topic][1] if name in keep]


def table_dtypes(topic: str) -> dict[str, str]:
    """pandas dtype of each column of a topic's table (list fields: object, holding tuples)."""
    scalar = scalar_dtypes(topic)
    return {name: scalar.get(name, "object") for name in table_fields(topic)}


@dataclass
class Run:
    """One loaded log: where it is, what it says about itself, and its tables (without identity)."""

    path: Path
    run: str  # the run's folder, relative to the folder searched
    metadata: dict[str, str]
    end: dict[str, str]  # the `pbrl_end` record; empty when the log was cut before it
    complete: bool  # the file reached its footer (not truncated)
    error: str  # why reading stopped, for a truncated log
    tables: dict[str, pd.DataFrame]
    damage: str = ""  # for a damaged log (CRC or structure check failed): where and what was lost
    running: str = ""  # the live process holding the run's job directory (pbrl.job.directory.lock_holder)
    wall_s: float = float("nan")  # seconds from the first to the last record (of those read, for a truncated log)
    group: str = ""  # what it is pooled with (analysis.tables.groups; set by load_dir); "" means its condition

    @property
    def damaged(self) -> bool:
        return bool(self.damage)

    @property
    def status(self) -> str:
        """running (its job directory is locked by a live process), damaged (bytes failed the CRC or
        structure checks; the records before the damage were read), complete | interrupted | failed
        (from `pbrl_end`), truncated (no end), or unknown."""
        if self.running:
            return "running"
        if self.damage:
            return "damaged"
        if not self.complete:
            return "truncated"
        return self.end.get("status", "unknown")

    @property
    def records(self) -> int:
        return sum(len(t) for t in self.tables.values())

    @property
    def identity(self) -> dict[str, object]:
        m = self.metadata
        return {
            "run": self.run,
            "task": m["task"],
            "condition": m["condition"],
            "group": self.group or m["condition"],
            "seed": int(m["seed"]),
            "kernel_size": int(m["kernel_size"]) if m["kernel_size"] else pd.NA,
            "history": int(m["history"]),
        }

    @property
    def config(self) -> dict:
        return json.loads(self.metadata["config"])

    @property
    def model_input(self) -> str:
        """What the run's model read (`pbrl.models.model_input`): logs before schema version 3 had only
        `obs_action`; "" without a model."""
        if not self.metadata["kernel_size"]:
            return ""
        return self.metadata.get("model_input") or model_input.LEGACY


def find_logs(path: Path) -> list[Path]:
    """Every `log.mcap` under a folder (recursively, sorted), or the file itself."""
    path = Path(path)
    if path.is_file():
        return [path]
    if not path.is_dir():
        raise FileNotFoundError(f"{path}: no such file or folder")
    return sorted(p for p in path.rglob(LOG_NAME) if p.is_file())


def other_mcaps(path: Path) -> list[Path]:
    """MCAP files under a folder that are not a run's `log.mcap` (a resume in progress, a log moved
    aside by a restart, ...): not analysed, but worth listing."""
    path = Path(path)
    if not path.is_dir():
        return []
    return sorted(p for p in path.rglob("*.mcap") if p.is_file() and p.name != LOG_NAME)


def load_run(
    path: Path,
    root: Path | None = None,
    arrays: bool = False,
    want_arrays: Callable[[int, str], bool] | None = None,
    tables: Iterable[str] = tuple(TABLES),
    progress: Callable[[int], None] | None = None,
    cache: Cache | None = Cache(),
) -> Run:
    """Read one log.

    arrays: also read the episodes' array fields, for the episodes where `want_arrays(generation,
        role)` is true (all of them when it is None); the others hold None there.
    tables: which of TABLES to read.
    progress: called with the number of messages read since the last call (every 4096).
    cache: where the tables are cached (`analysis.tables.cache`; default beside the log), None: no cache.
        Without arrays, a valid entry is read instead of the log; a complete read stores one.
    Raises LogError naming the file when it is not a readable pbrl log of this schema.
    """
    path = Path(path)
    if path.stat().st_size == 0:
        raise LogError(f"{path}: empty file")
    tables = tuple(tables)
    key = log_key(path) if cache is not None else None
    hit = cache.lookup(path, key, tables) if key is not None and not arrays else None
    if hit is not None and not cache.verify:
        check.metadata(path, hit.metadata)
        check.records(path, hit.metadata, hit.tables)
        return _cached_run(path, root, hit, progress)
    metadata = read_metadata(path)
    check.metadata(path, metadata)
    read = _read_records(path, metadata, tables, arrays, want_arrays, progress)
    frames = _frames(read, metadata)
    check.records(path, metadata, frames)
    running = _running(path)
    scan = read.scan
    end = scan.metadata.get("pbrl_end", {})
    if hit is not None:
        _compare(path, hit, frames)
    # a complete log: from its summary, as a cached read gives it; else the records read
    wall_s = _summary_wall_s(path) if scan.complete else read.seconds
    if key is not None and scan.complete and not scan.damage and end and not running:
        cache.store(path, key, metadata, end, frames, wall_s)  # before the arrays: they stay in the log
    if read.read_arrays:
        columns = zip(*read.arrays_of) if read.arrays_of else ((),) * 4
        for name, values in zip(("observations", "actions", "rewards", "final_observation"), columns):
            frames["episodes"][name] = pd.Series(values, dtype=object)
    run = Run(
        path=path,
        run=run_name(path, root),
        metadata=metadata,
        end=end,
        complete=scan.complete,
        error=scan.error,
        tables=frames,
        damage=scan.damage,
        running=running,
        wall_s=wall_s,
    )
    if not run.complete:
        _warn_partial(run, scan)
    return run


def _compare(path: Path, hit, frames: dict[str, pd.DataFrame]) -> None:
    """--verify: one CacheWarning for a cache entry whose tables differ from the log's (the log's are used)."""
    differ = [t for t, f in frames.items() if t in hit.tables and not hit.tables[t].equals(f)]
    if differ:
        warnings.warn(
            f"{path}: its cached {', '.join(differ)} differ from the log; the log's are used and cached again",
            CacheWarning,
            stacklevel=3,
        )


def _cached_run(path: Path, root: Path | None, hit, progress: Callable[[int], None] | None) -> Run:
    """The Run of a valid cache entry (a complete, undamaged, closed log)."""
    if progress is not None:
        progress(sum(len(f) for f in hit.tables.values()))
    return Run(
        path,
        run_name(path, root),
        hit.metadata,
        hit.end,
        True,
        "",
        hit.tables,
        running=_running(path),
        wall_s=hit.wall_s,
    )


@dataclass
class _Records:
    """What one pass over a log's messages gathered, per topic read: the rows (tuples in `stored`
    order) and, for episodes, the float64 sums of their rewards and the arrays asked for."""

    scan: LogScan
    wanted: dict[str, str]  # topic -> table name
    stored: dict[str, list[str]]  # topic -> the fields the log's schema version has, in order
    missing: dict[str, dict[str, object]]  # topic -> fields an older log lacks, with their value
    rows: dict[str, list[tuple]]
    sums: list[tuple[float, float]] = field(default_factory=list)  # per episode: sum of rewards, of |rewards|
    arrays_of: list[tuple] = field(default_factory=list)
    read_arrays: bool = False
    first: int | None = None  # log time of the first and the last message read (ns)
    last: int | None = None

    @property
    def seconds(self) -> float:
        return (self.last - self.first) / 1e9 if self.first is not None else float("nan")


def _read_records(path: Path, metadata: dict, tables, arrays: bool, want_arrays, progress) -> _Records:
    """One pass over the log: every message of the topics of `tables`, decoded to its stored fields
    (list fields as tuples); LogError for a log that cannot be trusted (altered, corrupt, a schema
    mismatch, an episode whose true_return is not the sum of its rewards)."""
    wanted = {TABLES[t]: t for t in tables}
    missing = schema.missing_fields(metadata["schema_version"])  # fields an older log lacks
    stored = {topic: [f for f in table_fields(topic) if f not in missing.get(topic, {})] for topic in wanted}
    read = _Records(LogScan(path), wanted, stored, missing, {topic: [] for topic in wanted})
    read.read_arrays = arrays and "/episode" in wanted
    getters = {topic: _row_getter(topic, stored[topic]) for topic in wanted}
    since = 0
    try:
        for topic, msg, log_time in iter_log(path, topics=set(wanted), scan=read.scan):
            read.rows[topic].append(getters[topic](msg))
            read.first = log_time if read.first is None else read.first
            read.last = log_time
            if topic == "/episode":
                _episode_read(read, msg, want_arrays)
            since += 1
            if progress is not None and since == 4096:
                progress(since)
                since = 0
    except LogError:
        raise
    except AttributeError as err:  # the file's schema lacks a field this analysis reads
        raise LogError(f"{path}: schema mismatch ({err})") from err
    except Exception as err:  # corrupt bytes in a chunk (zstd, protobuf decode), an unknown channel, ...
        raise LogError(f"{path}: corrupt log ({type(err).__name__}: {err})") from err
    if progress is not None and since:
        progress(since)
    if read.scan.altered:
        raise LogError(f"{path}: altered log ({read.scan.damage})")
    if "/episode" in wanted:
        check.returns(path, read.rows["/episode"], stored["/episode"], read.sums)
    return read


def _row_getter(topic: str, fields: list[str]) -> Callable:
    """msg -> the tuple of its `fields`; repeated fields (a ranking's lists) as tuples of numbers."""
    get = operator.attrgetter(*fields)
    lists = [i for i, f in enumerate(fields) if f in set(list_fields(topic))]
    if len(fields) == 1:
        return (lambda msg: (tuple(get(msg)),)) if lists else (lambda msg: (get(msg),))
    if not lists:
        return get
    return lambda msg: tuple(tuple(v) if i in lists else v for i, v in enumerate(get(msg)))


def _episode_read(read: _Records, msg, want_arrays) -> None:
    """An episode's rewards summed (for check.returns) and its arrays kept when asked for."""
    rewards = np.array(msg.rewards, dtype=np.float32)
    read.sums.append((rewards.sum(dtype=np.float64), np.abs(rewards).sum(dtype=np.float64)))
    if read.read_arrays:
        wanted_here = want_arrays is None or want_arrays(msg.generation, msg.role)
        read.arrays_of.append(_episode_arrays(msg, rewards) if wanted_here else (None,) * 4)


def _frames(read: _Records, metadata: dict) -> dict[str, pd.DataFrame]:
    """The tables of the rows read, with the fields an older log lacks filled in and the schema's dtypes."""
    frames = {}
    for topic, name in read.wanted.items():
        frame = pd.DataFrame.from_records(read.rows[topic], columns=read.stored[topic])
        for col, default in read.missing.get(topic, {}).items():  # oracle_label = label (version 1), the rest constant
            frame[col] = frame["label"] if col == "oracle_label" else default
        frame = frame[table_fields(topic)].astype(table_dtypes(topic))
        if "role" in frame:
            frame["role"] = frame["role"].astype("category")
        frames[name] = frame
    return frames


def _warn_partial(run: Run, scan: LogScan) -> None:
    """The one TruncatedLogWarning of a log read in part."""
    warnings.warn(
        f"{run.path}: {'running (' + run.running + '); ' if run.running else ''}"
        f"{'damaged' if run.damaged else 'truncated'} log; recovered {run.records} records "
        f"({', '.join(f'{len(f)} {n}' for n, f in run.tables.items())}) "
        + (f"before the damage ({scan.damage})" if run.damaged else "up to its last complete chunk"),
        TruncatedLogWarning,
        stacklevel=3,
    )


def _summary_wall_s(path: Path) -> float:
    """Seconds from the first to the last record of a complete log, from its summary's statistics."""
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    stats = summary.statistics if summary is not None else None
    return (
        (stats.message_end_time - stats.message_start_time) / 1e9
        if stats is not None and stats.message_count
        else float("nan")
    )


def _running(path: Path) -> str:
    """The live process holding the log's job directory, described; empty when none does."""
    holder = lock_holder(path.parent)
    return holder.describe() if holder is not None else ""


def _episode_arrays(msg, rewards: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray | None]:
    steps = msg.steps
    obs = np.asarray(msg.observations, dtype=np.float32).reshape(steps, msg.obs_dim)
    act = np.asarray(msg.actions, dtype=np.float32).reshape(steps, msg.act_dim)
    final = getattr(msg, "final_observation", None)  # absent from the schema of logs before version 3
    final = np.asarray(final, dtype=np.float32) if final is not None and len(final) else None
    return obs, act, rewards, final


def run_name(path: Path, root: Path | None) -> str:
    """The run's folder relative to the searched folder; the folder's own path for a single file."""
    folder = path.parent
    if root is not None:
        rel = folder.relative_to(root)
        if str(rel) != ".":
            return rel.as_posix()
        return root.name or str(root)
    return folder.as_posix()


def message_count(path: Path) -> int | None:
    """The message count in a complete log's summary (cheap: read from the end); None without one."""
    try:
        with open(path, "rb") as f:
            summary = make_reader(f).get_summary()
        return int(summary.statistics.message_count) if summary and summary.statistics else None
    except Exception:  # truncated or foreign: no summary to read
        return None
