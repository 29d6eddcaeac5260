"""Labels files as a table: the answers people gave to pairs of saved logs (`analysis.label`'s
output, pbrl/feedback/human/labels.py), one row per /label record, cached like a run's tables
(`analysis.tables.cache`, table `labels`).

A labels file is an MCAP file with a `pbrl_labels` metadata record; beside the runs it is one of a
folder's other MCAP files (`Dataset.others`), never a `log.mcap`.
"""

from __future__ import annotations

import operator
from pathlib import Path

import pandas as pd

from analysis.tables import check
from analysis.tables.cache import Cache, log_key
from pbrl.feedback.human.labels import FIELDS, TOPIC
from pbrl.log.reader import LogError, LogScan, iter_log, scan_log

TABLE = "labels"
_DTYPES = {"uint64": "int64", "int64": "int64", "double": "float64", "string": "object"}
COLUMNS = [name for name, _ in FIELDS]


def is_labels_file(path: Path) -> bool:
    """A readable MCAP file with a `pbrl_labels` metadata record."""
    try:
        return "pbrl_labels" in scan_log(path).metadata
    except (LogError, OSError):
        return False


def load_labels(path: Path, cache: Cache | None = Cache()) -> pd.DataFrame:
    """The /label records of one labels file (COLUMNS, typed from the file format's FIELDS); a closed,
    complete, undamaged file is cached, and read from a valid cache entry instead."""
    path = Path(path)
    key = log_key(path) if cache is not None else None
    hit = cache.lookup(path, key, (TABLE,)) if key is not None else None
    if hit is not None:
        return _checked(path, hit.tables[TABLE])
    scan = LogScan(path)
    get = operator.attrgetter(*COLUMNS)
    rows = [get(msg) for _, msg, _ in iter_log(path, topics={TOPIC}, scan=scan)]
    frame = _checked(path, pd.DataFrame.from_records(rows, columns=COLUMNS).astype({n: _DTYPES[k] for n, k in FIELDS}))
    end = scan.metadata.get("pbrl_end", {})
    if key is not None and scan.complete and not scan.damage and end:
        cache.store(path, key, scan.metadata.get("pbrl_labels", {}), end, {TABLE: frame})
    return frame


def _checked(path: Path, frame: pd.DataFrame) -> pd.DataFrame:
    try:
        check.labels(frame)
    except check.Altered as err:
        raise LogError(f"{path}: altered labels file: {err}") from None
    return frame


def load_labels_files(
    paths: list[Path], cache: Cache | None = Cache(), bad: list[tuple[Path, str]] | None = None
) -> pd.DataFrame:
    """Every labels file among `paths` (others are skipped), concatenated with its `labels_file` in front.
    bad: where a labels file that cannot be used (altered, unreadable) is listed with the reason."""
    parts = []
    for path in paths:
        if not is_labels_file(path):
            continue
        try:
            parts.append(load_labels(path, cache).assign(labels_file=str(path)))
        except (LogError, OSError) as err:
            if bad is not None:
                bad.append((path, str(err)))
    if not parts:
        empty = pd.DataFrame({n: pd.Series(dtype=_DTYPES[k]) for n, k in FIELDS})
        return empty.assign(labels_file=pd.Series(dtype=object))[["labels_file", *COLUMNS]]
    return pd.concat(parts, ignore_index=True)[["labels_file", *COLUMNS]]
