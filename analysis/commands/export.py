"""`python -m analysis.export DIR -o OUT [--format parquet|csv]`: every run's records as tables.

Writes OUT/episodes, OUT/preferences, OUT/models, OUT/generations, OUT/rankings (`.parquet` or `.csv`), one row per
logged record with the run's identity in front (`run`, `task`, `condition`, `seed`, `kernel_size`,
`history`), then the record's fields as in the log (docs/reference/log.md). Episodes keep their
arrays as list columns, flat and row-major as logged: `observations` (steps * obs_dim float32),
`actions` (steps * act_dim), `rewards` (steps). In CSV (which has no lists) they are JSON arrays of
the float32 values, which parse back to the same float32 numbers; a ranking's lists (`episodes`,
`order`, `groups`, `returns`, `predicted`, ...) are list columns too (JSON arrays in CSV). `--no-arrays` leaves the arrays
out; the tables then come from the cache of derived tables where it is valid (`analysis.tables.cache`).

Runs are read and written one at a time (a Parquet row group per run), so memory stays that of one
run. Parquet files open with pandas (`pd.read_parquet`), polars (`pl.read_parquet`) and DuckDB
(`SELECT * FROM 'OUT/episodes.parquet'`). `group` is the run's group (`analysis.tables.groups`: the runs
it is pooled with, which differ from it only in the seed), from every log's metadata read first.
Logs that cannot be read, or whose records were altered, are skipped with one line each.

The tables are complete or absent: written into a staging folder inside OUT and moved into place
at the end, `complete.json` last (`analysis.outputs`), so a killed export leaves no partial table.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.csv as pacsv
import pyarrow.parquet as pq
from tqdm.auto import tqdm

from analysis.cli import Parser, UsageError, add_cache_arguments, cache_of, one_line_errors
from analysis.outputs import OutputFolder
from analysis.tables.cache import Cache
from analysis.tables.dataset import concat, group_labels
from analysis.tables.load import TABLES, LogError, find_logs, load_run, scalar_dtypes, table_fields, warning_lines
from pbrl.log import schema

ARRAYS = ("observations", "actions", "rewards")
_ARROW = {"int64": pa.int64(), "float64": pa.float64(), "object": pa.string(), "bool": pa.bool_()}
_LIST_OF = {
    "uint64[]": pa.int64(),
    "uint32[]": pa.int64(),
    "double[]": pa.float64(),
    "float[]": pa.float32(),
}  # a ranking's lists


def schema_of(table: str, arrays: bool = True) -> pa.Schema:
    """The Arrow schema of one exported table (the same for every run, so files concatenate); the
    episodes' array columns only with `arrays`."""
    fields = [
        pa.field("run", pa.string()),
        pa.field("task", pa.string()),
        pa.field("condition", pa.string()),
        pa.field("group", pa.string()),
        pa.field("seed", pa.int64()),
        pa.field("kernel_size", pa.int64()),
        pa.field("history", pa.int64()),
    ]
    topic = TABLES[table]
    kinds = dict(schema.TOPICS[topic][1])
    scalar = scalar_dtypes(topic)
    fields += [
        pa.field(name, _ARROW[scalar[name]] if name in scalar else pa.list_(_LIST_OF[kinds[name]]))
        for name in table_fields(topic)
    ]
    if table == "episodes" and arrays:
        fields += [pa.field(name, pa.list_(pa.float32())) for name in ARRAYS]
    return pa.schema(fields)


def _list_column(arrays: pd.Series) -> pa.ListArray:
    """A Series of float32 arrays -> list<float32>, built from one flat buffer and offsets."""
    flat = [np.asarray(a, dtype=np.float32).reshape(-1) for a in arrays]
    offsets = np.zeros(len(flat) + 1, dtype=np.int32)
    np.cumsum([a.size for a in flat], out=offsets[1:])
    values = np.concatenate(flat) if flat else np.zeros(0, dtype=np.float32)
    return pa.ListArray.from_arrays(pa.array(offsets), pa.array(values, type=pa.float32()))


def to_arrow(frame: pd.DataFrame, table: str) -> pa.Table:
    """One run's table (with identity columns, as `analysis.tables.dataset.concat` gives it) -> Arrow."""
    schema = schema_of(table, arrays=all(a in frame for a in ARRAYS))
    columns = []
    for f in schema:
        col = frame[f.name]
        if f.name in ARRAYS:
            columns.append(_list_column(col))
        elif pa.types.is_list(f.type):  # a ranking's lists (tuples)
            columns.append(pa.array([list(v) for v in col], type=f.type))
        elif f.name == "kernel_size":
            columns.append(pa.array(col.astype("Int64"), type=pa.int64()))  # NA without a model: null
        elif f.type == pa.string():  # pandas strings, categories (role) or str objects
            columns.append(pa.array(col.to_numpy() if col.dtype == object else col).cast(pa.string()))
        else:
            columns.append(pa.array(col.to_numpy(), type=f.type))
    return pa.Table.from_arrays(columns, schema=schema)


def _csv_ready(t: pa.Table) -> pa.Table:
    """List columns as JSON text, for CSV (the episodes' arrays as float32 values)."""
    for i, f in enumerate(t.schema):
        if not pa.types.is_list(f.type):
            continue
        if f.name in ARRAYS:
            text = [
                json.dumps(np.asarray(v, dtype=np.float32).tolist()) for v in t.column(i).to_numpy(zero_copy_only=False)
            ]
        else:
            text = [json.dumps(v) for v in t.column(i).to_pylist()]
        t = t.set_column(i, pa.field(f.name, pa.string()), pa.array(text, type=pa.string()))
    return t


def export(
    path: Path,
    out: Path,
    fmt: str = "parquet",
    progress: bool = True,
    arrays: bool = True,
    cache: Cache | None = Cache(),
) -> dict[str, Path]:
    """Write the five tables (`TABLES`) of every log under `path` into `out`; returns table -> file. Logs that
    cannot be read are skipped with a line on stderr; UsageError when none can. arrays: the episodes'
    per-step arrays too (read from the logs); cache: as for `analysis.tables.load.load_run`."""
    path, out = Path(path), Path(out)
    logs = find_logs(path)
    root = path if path.is_dir() else None
    folder = OutputFolder(out, "analysis.export")
    with folder as stage:
        files = {t: stage / f"{t}.{fmt}" for t in TABLES}
        labels = group_labels(logs, root)
        writers: dict[str, object] = {}
        exported, first_error = 0, ""
        try:
            with warning_lines():
                for log in tqdm(logs, desc="exporting", unit="run", disable=not progress):
                    try:
                        run = load_run(log, root, arrays=arrays, cache=cache)
                    except LogError as err:
                        if len(logs) == 1:
                            raise
                        print(f"skipped: {err}", file=sys.stderr)
                        first_error = first_error or str(err)
                        continue
                    run.group = labels.get(log, "")
                    exported += 1
                    for table in TABLES:
                        t = to_arrow(concat([run], table), table)
                        if fmt == "csv":
                            t = _csv_ready(t)
                        if table not in writers:
                            writers[table] = (
                                pq.ParquetWriter(files[table], t.schema, compression="zstd")
                                if fmt == "parquet"
                                else pacsv.CSVWriter(files[table], t.schema)
                            )
                        writers[table].write_table(t)
        finally:
            for w in writers.values():
                w.close()
        if not exported:
            raise UsageError(
                first_error
                if len(logs) == 1
                else f"{path}: none of its {len(logs)} log.mcap files could be exported (first: {first_error})"
            )
        for table, file in files.items():  # a table no run had a row for still gets its (empty) file
            if table not in writers:
                t = pa.Table.from_pylist([], schema=schema_of(table, arrays))
                if fmt == "parquet":
                    pq.write_table(t, file)
                else:
                    pacsv.write_csv(_csv_ready(t), file)
        folder.commit()
    return {t: out / f.name for t, f in files.items()}


def parser() -> argparse.ArgumentParser:
    p = Parser(
        prog="python -m analysis.export",
        description="Export the episodes, preferences, model rounds, generations and rankings of every pbrl log under a folder as tables.",
    )
    p.add_argument("path", type=Path, help="a folder searched recursively for log.mcap files, or one log")
    p.add_argument(
        "-o",
        "--out",
        type=Path,
        required=True,
        help="output folder (created): episodes, preferences, models, generations, rankings",
    )
    p.add_argument("--format", choices=["parquet", "csv"], default="parquet", help="file format (default: parquet)")
    p.add_argument(
        "--no-arrays",
        action="store_true",
        help="episodes without their per-step arrays (observations, actions, rewards)",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_cache_arguments(p)
    return p


@one_line_errors
def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    if not find_logs(args.path):
        raise UsageError(f"{args.path}: no log.mcap in it or under it")
    files = export(
        args.path,
        args.out,
        args.format,
        progress=not args.no_progress and sys.stderr.isatty(),
        arrays=not args.no_arrays,
        cache=cache_of(args),
    )
    for table, file in files.items():
        print(f"{table}: {file}")
    return 0
