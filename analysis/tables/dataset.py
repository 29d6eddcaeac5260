"""Every run under a folder as one `Dataset`: its logs read side by side (`load_dir`: a worker
process per CPU, each log read whole by one; `analysis.tables.load.load_run` reads it), their
tables concatenated with the run-identity columns in front (`concat`), the logs that cannot be
read listed with their reasons (`BadLog`), and each run's group assigned (`analysis.tables.groups`:
runs are pooled over seeds only). The labels files beside the logs become the `labels` table.
"""

from __future__ import annotations

import concurrent.futures
import itertools
import json
import multiprocessing
import os
import signal
import warnings
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd
from tqdm.auto import tqdm

from analysis.tables import check, groups
from analysis.tables.cache import Cache
from analysis.tables.labels import load_labels_files
from analysis.tables.load import IDENTITY, TABLES, Run, find_logs, load_run, other_mcaps, run_name, table_dtypes
from pbrl.log.reader import LogError, read_metadata


@dataclass
class BadLog:
    path: Path
    reason: str


@dataclass
class Dataset:
    """Every run found under a folder, with their tables concatenated (identity columns in front)."""

    root: Path
    runs: list[Run] = field(default_factory=list)
    bad: list[BadLog] = field(default_factory=list)
    truncated: list[Run] = field(default_factory=list)
    others: list[Path] = field(default_factory=list)  # other *.mcap files, not analysed
    tables: dict[str, pd.DataFrame] = field(default_factory=dict)

    @property
    def episodes(self) -> pd.DataFrame:
        return self.tables["episodes"]

    @property
    def preferences(self) -> pd.DataFrame:
        return self.tables["preferences"]

    @property
    def models(self) -> pd.DataFrame:
        return self.tables["models"]

    @property
    def generations(self) -> pd.DataFrame:
        return self.tables["generations"]

    @property
    def rankings(self) -> pd.DataFrame:
        return self.tables["rankings"]

    @property
    def labels(self) -> pd.DataFrame:
        """The answers of the labels files among `others` (`analysis.tables.labels`)."""
        return self.tables["labels"]

    @property
    def identity(self) -> pd.DataFrame:
        """One row per run: the IDENTITY columns."""
        return _identity_frame([r.identity for r in self.runs])


def load_dir(
    path: Path,
    arrays: bool = False,
    want_arrays: Callable[[int, str], bool] | None = None,
    tables: Iterable[str] = tuple(TABLES),
    progress: bool = True,
    jobs: int | None = None,
    cache: Cache | None = Cache(),
) -> Dataset:
    """Load every log under `path` (or the one file). Bad logs are listed in `Dataset.bad`, truncated
    ones are loaded and also listed in `Dataset.truncated`.

    jobs: worker processes reading logs side by side (None: one per CPU this process may use, at
    most one per log; 1, or a `want_arrays` given: in this process). Each log is read whole by one
    worker; the runs come back in file order, so the result does not depend on `jobs`.
    cache: as for `load_run`."""
    root = Path(path)
    tables = tuple(tables)
    logs = find_logs(root)
    ds = Dataset(root=root, others=other_mcaps(root))
    base = root if root.is_dir() else None
    if jobs is None:
        jobs = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
    jobs = 1 if want_arrays is not None else max(1, min(jobs, len(logs)))  # a callable need not pickle
    with tqdm(
        total=sum(p.stat().st_size for p in logs), unit="B", unit_scale=True, desc="loading logs", disable=not progress
    ) as bar:
        if jobs == 1:
            results = (_load_one(log, base, arrays, want_arrays, tables, cache) for log in logs)
        else:
            start = "fork" if "fork" in multiprocessing.get_all_start_methods() else "spawn"  # fork: no re-imports
            pool = concurrent.futures.ProcessPoolExecutor(
                jobs, mp_context=multiprocessing.get_context(start), initializer=_ignore_sigint
            )
            results = pool.map(
                _load_one, logs, *(itertools.repeat(x) for x in (base, arrays, want_arrays, tables, cache))
            )
        try:
            for log, (outcome, caught) in zip(logs, results):
                for w in caught:  # a worker's warnings (truncated logs), raised here as if read here
                    warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
                if isinstance(outcome, LogError):
                    ds.bad.append(BadLog(log, str(outcome)))
                else:
                    ds.runs.append(outcome)
                    if not outcome.complete:
                        ds.truncated.append(outcome)
                bar.set_postfix_str(run_name(log, base), refresh=False)
                bar.update(log.stat().st_size)
        except BaseException:  # Ctrl-C, or an error here: the workers' reads are not waited for
            if jobs > 1:
                _stop(pool)
            raise
        finally:
            if jobs > 1:
                pool.shutdown(cancel_futures=True)
    group_runs(ds.runs)
    ds.tables = {name: concat(ds.runs, name) for name in tables}
    bad_labels: list[tuple[Path, str]] = []
    ds.tables["labels"] = load_labels_files(ds.others, cache, bad_labels)
    ds.bad += [BadLog(p, reason) for p, reason in bad_labels]
    return ds


def _stop(pool: concurrent.futures.ProcessPoolExecutor) -> None:
    """End the pool's workers now (a read in progress is of no use to a command that stops)."""
    for process in list(getattr(pool, "_processes", {}).values()):  # no public way to end a busy worker
        process.terminate()
    pool.shutdown(wait=False, cancel_futures=True)


def _ignore_sigint() -> None:
    """In a worker: Ctrl-C is the parent's to handle (one line), not each worker's traceback."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def group_labels(logs: list[Path], root: Path | None = None) -> dict[Path, str]:
    """{log: group label} (`analysis.tables.groups`) from the metadata alone of every log whose metadata
    can be read, without reading their records (for commands that read one log at a time)."""
    found = {}
    for log in logs:
        try:
            meta = read_metadata(log)
            check.metadata(log, meta)
            check.config(meta, meta["schema_version"])
        except (LogError, OSError, check.Altered):
            continue
        found[log] = (run_name(log, root), meta["task"], meta["condition"], json.loads(meta["config"]))
    labels = groups.assign({run: (task, condition, config) for run, task, condition, config in found.values()})
    return {log: labels[run] for log, (run, *_) in found.items()}


def group_runs(runs: list[Run]) -> None:
    """Set each run's `group`: runs are pooled only over seeds (`analysis.tables.groups`)."""
    labels = groups.of_runs(runs)
    for r in runs:
        r.group = labels[r.run]


def _load_one(log: Path, base: Path | None, arrays: bool, want_arrays, tables, cache) -> tuple[Run | LogError, list]:
    """load_run in a worker: the run (or the LogError naming the log) and the warnings it raised."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            outcome = load_run(log, base, arrays, want_arrays, tables, cache=cache)
        except LogError as err:
            outcome = err
        except Exception as err:  # anything else: the run's one-line status, never a broken pool
            outcome = LogError(f"{log}: unreadable ({type(err).__name__}: {err})")
    return outcome, caught


def concat(runs: list[Run], name: str) -> pd.DataFrame:
    """One table over several runs, with the IDENTITY columns in front (run, task, condition as
    pandas strings; kernel_size nullable Int64, NA without a model)."""
    if not runs:
        empty = pd.DataFrame({k: pd.Series(dtype=v) for k, v in table_dtypes(TABLES[name]).items()})
        return pd.concat([_identity_frame([]), empty], axis=1)
    body = pd.concat([r.tables[name] for r in runs], ignore_index=True)
    rows = np.repeat(np.arange(len(runs)), [len(r.tables[name]) for r in runs])  # each row's run
    front = (
        _identity_frame([r.identity for r in runs]).take(rows).reset_index(drop=True)
    )  # typed once per run, then repeated
    return pd.concat([front, body], axis=1)


def _identity_frame(rows: list[dict]) -> pd.DataFrame:
    return _typed_identity(pd.DataFrame(rows, columns=list(IDENTITY)))


def _typed_identity(frame: pd.DataFrame) -> pd.DataFrame:
    for col in ("run", "task", "condition", "group"):
        frame[col] = frame[col].astype("string")
    frame["seed"] = frame["seed"].astype("int64")
    frame["kernel_size"] = frame["kernel_size"].astype("Int64")
    frame["history"] = frame["history"].astype("int64")
    return frame
