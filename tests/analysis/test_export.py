"""analysis.export: every record as a table, arrays exact, readable by pandas (and polars/DuckDB if installed)."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest
from helpers import messages

from analysis.commands import export
from pbrl.log.reader import scan_log


def _logged(runs_dir, task, condition, seed):
    return messages(runs_dir / task / condition / f"seed{seed}" / "log.mcap")[1]


@pytest.mark.slow
def test_parquet_round_trips_every_record_exactly(runs_dir, run_specs, tmp_path):
    files = export.export(runs_dir, tmp_path / "out", "parquet", progress=False)
    tables = {name: pd.read_parquet(path) for name, path in files.items()}
    for task, condition, seed, _ in run_specs:  # every record of every run, counted from the file
        counts = scan_log(runs_dir / task / condition / f"seed{seed}" / "log.mcap").counts
        for table, topic in (
            ("episodes", "/episode"),
            ("preferences", "/preference"),
            ("models", "/model"),
            ("generations", "/generation"),
        ):
            t = tables[table]
            mine = t[(t["task"] == task) & (t["condition"] == condition) & (t["seed"] == seed)]
            assert len(mine) == counts.get(topic, 0), (task, condition, table)
    for task, condition, seed in (
        ("copy_memory", "return_model", 2),
        ("pendulum_xy", "reward_model", 1),
    ):  # arrays, exactly
        log = _logged(runs_dir, task, condition, seed)
        eps = tables["episodes"]
        eps = eps[(eps["task"] == task) & (eps["condition"] == condition) & (eps["seed"] == seed)].sort_values(
            "episode"
        )
        for row, msg in zip(eps.itertuples(), log["/episode"]):
            assert row.episode == msg["episode"] and row.role == msg["role"] and row.policy_id == msg["policy_id"]
            for name in ("observations", "actions", "rewards"):
                got = np.asarray(getattr(row, name), dtype=np.float32)
                np.testing.assert_array_equal(got, np.asarray(msg[name], dtype=np.float32))
            assert row.true_return == msg["true_return"]
    assert (
        tables["episodes"]["observations"]
        .map(len)
        .eq(tables["episodes"]["steps"] * tables["episodes"]["obs_dim"])
        .all()
    )


def test_csv_arrays_parse_back_to_the_same_float32(runs_dir, tmp_path):
    one = runs_dir / "copy_memory" / "reward_model" / "seed1" / "log.mcap"
    files = export.export(one, tmp_path / "csv", "csv", progress=False)
    eps = pd.read_csv(files["episodes"])
    log = messages(one)[1]
    for row, msg in zip(eps.itertuples(), log["/episode"]):
        np.testing.assert_array_equal(
            np.asarray(json.loads(row.observations), dtype=np.float32),
            np.asarray(msg["observations"], dtype=np.float32),
        )
    prefs = pd.read_csv(files["preferences"])
    assert len(prefs) == len(log["/preference"]) and set(prefs["condition"]) == {"reward_model"}


def test_other_readers(runs_dir, tmp_path):
    files = export.export(runs_dir / "copy_memory", tmp_path / "o", "parquet", progress=False)
    n = len(pd.read_parquet(files["generations"]))
    if _has("polars"):
        import polars

        assert polars.read_parquet(files["generations"]).height == n
    if _has("duckdb"):
        import duckdb

        assert duckdb.sql(f"SELECT count(*) FROM '{files['generations']}'").fetchall()[0][0] == n
    import pyarrow.parquet as pq

    assert pq.read_table(files["episodes"]).schema.field("observations").type.value_type.bit_width == 32


def _has(module: str) -> bool:
    import importlib.util

    return importlib.util.find_spec(module) is not None
