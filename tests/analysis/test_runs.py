"""analysis.runs: one row per run from the summaries and metadata, statuses included."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest

from analysis.commands import runs
from pbrl.log.reader import LogScan, iter_log


def test_finished_runs_are_listed_complete_with_their_totals(runs_dir, run_specs):
    table = runs.list_runs(runs_dir)
    assert list(table.columns) == runs.COLUMNS
    assert len(table) == len(run_specs)
    for task, condition, seed, episodes in run_specs:
        row = table[table["path"] == f"{task}/{condition}/seed{seed}/log.mcap"].iloc[0]
        scan = LogScan(runs_dir / task / condition / f"seed{seed}" / "log.mcap")
        gens = [m for _, m, _ in iter_log(scan.path, topics={"/generation"}, scan=scan)]  # the file, read straight
        assert (row["task"], row["condition"], row["seed"], row["status"]) == (task, condition, seed, "complete")
        assert row["generations"] == len(gens) == episodes // 32
        assert row["training_episodes"] == 32 * (episodes // 32)
        assert row["preferences"] == scan.counts.get("/preference", 0)
        assert row["final"] == pytest.approx(
            np.mean([g.mean_best8 for g in gens[-100:]]), rel=1e-12
        )  # analysis.final's
        assert row["reason"] == ""
        assert row["wall_s"] >= 0


def test_statuses_running_truncated_damaged(runs_dir, tmp_path):
    src = runs_dir / "copy_memory" / "return_model" / "seed1" / "log.mcap"
    for name in ("locked", "killed", "garbage"):
        (tmp_path / name).mkdir()
    data = src.read_bytes()
    (tmp_path / "killed" / "log.mcap").write_bytes(data[: len(data) // 2])  # no end record, no summary
    (tmp_path / "locked" / "log.mcap").write_bytes(data[: len(data) // 2])
    (tmp_path / "garbage" / "log.mcap").write_bytes(b"not an mcap file at all")
    shutil.copy(src, tmp_path / "done.mcap")
    from pbrl.job.lock import JobLock

    with JobLock(tmp_path / "locked"):
        table = runs.list_runs(tmp_path).set_index("path")
    assert table.loc["locked/log.mcap", "status"] == "running"
    assert table.loc["killed/log.mcap", "status"] == "truncated"
    assert table.loc["garbage/log.mcap", "status"] == "damaged"
    killed = table.loc["killed/log.mcap"]
    assert 0 < killed["generations"] < 20 and killed["training_episodes"] == 32 * killed["generations"]


def test_verify_finds_a_flipped_bit_in_a_complete_log(runs_dir, tmp_path):
    src = runs_dir / "copy_memory" / "true_return" / "seed1" / "log.mcap"
    data = bytearray(src.read_bytes())
    data[len(data) // 3] ^= 0x10  # inside a chunk: the summary still says complete
    (tmp_path / "log.mcap").write_bytes(bytes(data))
    assert runs.list_runs(tmp_path, verify=True)["status"].tolist() == ["damaged"]
    assert runs.list_runs(src.parent, verify=True)["status"].tolist() == ["complete"]


def test_cli_formats(runs_dir, capsys):
    assert runs.main([str(runs_dir), "--json"]) == 0
    rows = [json.loads(line) for line in capsys.readouterr().out.splitlines()]
    assert {r["status"] for r in rows} == {"complete"} and len(rows) == 9
    assert runs.main([str(runs_dir), "--csv"]) == 0
    assert capsys.readouterr().out.splitlines()[0] == ",".join(runs.COLUMNS)
    assert runs.main([str(runs_dir)]) == 0
    assert "copy_memory/return_model/seed1/log.mcap" in capsys.readouterr().out


def test_cli_missing_folder(tmp_path, capsys):
    assert runs.main([str(tmp_path / "nope")]) == 2
    assert "nope" in capsys.readouterr().err


def test_final_generations_flag_changes_the_final(runs_dir, capsys):
    src = runs_dir / "copy_memory" / "true_return" / "seed1" / "log.mcap"
    gens = [m.mean_best8 for _, m, _ in iter_log(src, topics={"/generation"})]
    assert runs.main([str(src.parent), "--csv", "--final-generations", "3"]) == 0
    row = capsys.readouterr().out.splitlines()[1].split(",")
    assert float(row[runs.COLUMNS.index("final")]) == pytest.approx(np.mean(gens[-3:]), rel=1e-12)
