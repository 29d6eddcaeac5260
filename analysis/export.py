"""`python -m analysis.export DIR -o OUT [--format parquet|csv]`: every run's records as tables.

Writes OUT/episodes, OUT/preferences, OUT/models, OUT/generations (`.parquet` or `.csv`), one row per
logged record with the run's identity in front (`run`, `task`, `condition`, `seed`, `kernel_size`,
`history`), then the record's fields as in the log (docs/reference/log.md). Episodes keep their
arrays as list columns, flat and row-major as logged: `observations` (steps * obs_dim float32),
`actions` (steps * act_dim), `rewards` (steps). In CSV (which has no lists) they are JSON arrays of
the float32 values, which parse back to the same float32 numbers.

Runs are read and written one at a time (a Parquet row group per run), so memory stays that of one
run. Parquet files open with pandas (`pd.read_parquet`), polars (`pl.read_parquet`) and DuckDB
(`SELECT * FROM 'OUT/episodes.parquet'`).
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

from analysis.load import IDENTITY, TABLES, LogError, concat, find_logs, load_run, scalar_dtypes, warning_lines

ARRAYS = ("observations", "actions", "rewards")
_ARROW = {"int64": pa.int64(), "float64": pa.float64(), "object": pa.string(), "bool": pa.bool_()}


def schema_of(table: str) -> pa.Schema:
    """The Arrow schema of one exported table (the same for every run, so files concatenate)."""
    fields = [
        pa.field("run", pa.string()), pa.field("task", pa.string()), pa.field("condition", pa.string()),
        pa.field("seed", pa.int64()), pa.field("kernel_size", pa.int64()), pa.field("history", pa.int64()),
    ]  # fmt: skip
    fields += [pa.field(name, _ARROW[dtype]) for name, dtype in scalar_dtypes(TABLES[table]).items()]
    if table == "episodes":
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
    """One run's table (with identity columns, as `analysis.load.concat` gives it) -> Arrow."""
    schema = schema_of(table)
    columns = []
    for f in schema:
        col = frame[f.name]
        if f.name in ARRAYS:
            columns.append(_list_column(col))
        elif f.name == "kernel_size":
            columns.append(pa.array([None if pd.isna(v) else int(v) for v in col], type=pa.int64()))  # NA without a model
        elif f.type == pa.string():
            columns.append(pa.array(col.astype(str).tolist(), type=pa.string()))
        else:
            columns.append(pa.array(col.to_numpy(), type=f.type))
    return pa.Table.from_arrays(columns, schema=schema)


def _csv_ready(t: pa.Table) -> pa.Table:
    """List columns as JSON text, for CSV."""
    for name in ARRAYS:
        if name in t.column_names:
            i = t.column_names.index(name)
            text = [json.dumps(np.asarray(v, dtype=np.float32).tolist()) for v in t.column(name).to_numpy(zero_copy_only=False)]
            t = t.set_column(i, pa.field(name, pa.string()), pa.array(text, type=pa.string()))
    return t


def export(path: Path, out: Path, fmt: str = "parquet", progress: bool = True) -> dict[str, Path]:
    """Write the four tables of every log under `path` into `out`; returns table -> file. Logs that
    cannot be read are skipped with a line on stderr."""
    path, out = Path(path), Path(out)
    logs = find_logs(path)
    root = path if path.is_dir() else None
    out.mkdir(parents=True, exist_ok=True)
    files = {t: out / f"{t}.{fmt}" for t in TABLES}
    writers: dict[str, object] = {}
    try:
        with warning_lines():
            for log in tqdm(logs, desc="exporting", unit="run", disable=not progress):
                try:
                    run = load_run(log, root, arrays=True)
                except LogError as err:
                    print(f"skipped: {err}", file=sys.stderr)
                    continue
                for table in TABLES:
                    t = to_arrow(concat([run], table), table)
                    if fmt == "csv":
                        t = _csv_ready(t)
                    if table not in writers:
                        writers[table] = (pq.ParquetWriter(files[table], t.schema, compression="zstd") if fmt == "parquet"
                                          else pacsv.CSVWriter(files[table], t.schema))  # fmt: skip
                    writers[table].write_table(t)
    finally:
        for w in writers.values():
            w.close()
    for table, file in files.items():  # a table no run had a row for still gets its (empty) file
        if table not in writers:
            t = pa.Table.from_pylist([], schema=schema_of(table))
            if fmt == "parquet":
                pq.write_table(t, file)
            else:
                pacsv.write_csv(_csv_ready(t), file)
    return files


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="python -m analysis.export",
        description="Export the episodes, preferences, model rounds and generations of every pbrl log under a folder as tables.",
    )
    p.add_argument("path", type=Path, help="a folder searched recursively for log.mcap files, or one log")
    p.add_argument("-o", "--out", type=Path, required=True, help="output folder (created): episodes, preferences, models, generations")
    p.add_argument("--format", choices=["parquet", "csv"], default="parquet", help="file format (default: parquet)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    return p


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    try:
        if not find_logs(args.path):
            print(f"no log.mcap under {args.path}", file=sys.stderr)
            return 1
    except FileNotFoundError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    files = export(args.path, args.out, args.format, progress=not args.no_progress and sys.stderr.isatty())
    for table, file in files.items():
        print(f"{table}: {file}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
