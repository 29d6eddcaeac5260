"""analysis.report end to end on real tiny logs plus bad ones: figures, CSVs, Table 1, report.md."""

from __future__ import annotations

import contextlib
import io
import json
import shutil
import subprocess
import sys
from pathlib import Path

import matplotlib.image
import numpy as np
import pandas as pd
import pytest

from analysis.metrics import table1 as tables
from analysis.report import command as report
from analysis.report.table1 import table1_markdown
from analysis.tables.dataset import load_dir
from pbrl.log.reader import read_metadata

pytestmark = pytest.mark.slow  # builds a whole report (figures, PDFs) over the shared runs

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def produced(runs_dir, tmp_path_factory):
    """The report over a copy of the runs with three bad logs and a truncated one added."""
    root = tmp_path_factory.mktemp("report_runs")
    shutil.copytree(runs_dir, root / "runs")
    bad = root / "runs" / "broken"
    for name in ("empty", "foreign", "killed"):
        (bad / name).mkdir(parents=True)
    (bad / "empty" / "log.mcap").write_bytes(b"")
    (bad / "foreign" / "log.mcap").write_bytes(b"PK\x03\x04 a zip, say")
    data = (runs_dir / "copy_memory" / "reward_model" / "seed2" / "log.mcap").read_bytes()
    (bad / "killed" / "log.mcap").write_bytes(data[: len(data) // 2])
    (root / "runs" / "copy_memory" / "true_return" / "seed1" / "log.incomplete-1.mcap").write_bytes(b"")
    out = root / "out"
    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        rc = report.main([str(root / "runs"), "-o", str(out), "--no-progress", "--pdf"])
    assert rc == 0
    lines = [line for line in err.getvalue().splitlines() if line.startswith("warning:")]
    assert len(lines) == 1 and str(bad / "killed" / "log.mcap") in lines[0] and "records" in lines[0]
    return root / "runs", out


def test_writes_figures_tables_and_report(produced):
    _, out = produced
    prov = json.loads((out / "provenance.json").read_text())  # the report says how it was made
    assert prov["command"] and prov["runs"]
    for name in ("figure2", "figure3", "figure4", "preference_rate"):
        assert (out / f"{name}.pdf").read_bytes().startswith(b"%PDF")
        img = matplotlib.image.imread(out / f"{name}.png")
        assert img.shape[0] > 300 and img.shape[1] > 600
        assert img[..., :3].std() > 0.05  # drawn on, not a blank canvas
    for name in (
        "figure2",
        "figure3",
        "figure4",
        "preference_rate",
        "generations",
        "runs",
        "seeds",
        "bad_logs",
        "table1",
    ):
        assert (out / f"{name}.csv").stat().st_size > 0


def test_figure_data_aligns_runs_and_bins_predictions(produced):
    _, out = produced
    fig2 = pd.read_csv(out / "figure2.csv")
    assert set(map(tuple, fig2[["task", "condition"]].drop_duplicates().to_numpy())) == {
        ("copy_memory", c) for c in ("return_model", "reward_model", "true_return", "no_memory")
    } | {("pendulum_xy", c) for c in ("return_model", "reward_model", "true_return")}
    # A folder mixing settings: copy_memory's return-model seeds 1 and 2 ran 640 and 480 episodes, so they
    # are two groups, each its own line with no band, never "2 runs" of one condition.
    rm = fig2[(fig2["task"] == "copy_memory") & (fig2["condition"] == "return_model")]
    assert set(rm["group"]) == {"return_model · budget.episodes=640", "return_model · budget.episodes=480"}
    assert (rm["runs"] == 1).all() and np.allclose(rm["q25"], rm["mean"]) and np.allclose(rm["q75"], rm["mean"])
    assert rm.groupby("group")["episodes"].max().to_dict() == {
        "return_model · budget.episodes=640": 640,
        "return_model · budget.episodes=480": 480,
    }
    # Two seeds of one setting are one group, with a band between them; the killed copy of seed 2 is seed 2 again.
    rw = fig2[(fig2["task"] == "copy_memory") & (fig2["condition"] == "reward_model")]
    assert set(rw["group"]) == {"reward_model"} and (rw["runs"] == 2).all() and (rw["q25"] <= rw["q75"]).all()
    assert (rw["q75"] - rw["q25"]).max() > 0
    fig3 = pd.read_csv(out / "figure3.csv")
    assert set(fig3["condition"]) == {"return_model", "reward_model"}
    assert (fig3[fig3["task"] == "copy_memory"].groupby("group").size() == 20).all()
    fig4 = pd.read_csv(out / "figure4.csv")
    assert set(fig4["metric"]) == {"error_rate", "loss"}
    assert ((fig4["mean"] > 0) & (fig4["mean"] < 2)).all()


def test_table1_is_read_from_the_metadata(produced):
    runs, out = produced
    t1 = pd.read_csv(out / "table1.csv", header=[0, 1], index_col=[0, 1], dtype=str, keep_default_na=False)
    for task in ("copy_memory", "pendulum_xy"):
        for variant in ("return_model", "reward_model"):
            meta = read_metadata(runs / task / variant / "seed1" / "log.mcap")
            assert str(t1.loc[("Return (reward) model", "Parameters"), (task, variant)]) == meta["model_params"]
            assert (
                str(t1.loc[("Return (reward) model", "Receptive field (K-1)(2^L-1)+1"), (task, variant)])
                == meta["receptive_field_table1"]
            )
            assert str(t1.loc[("Policy", "History length"), (task, variant)]) == meta["history"]
    # the paper's Table 1 counts, as the logs report them
    assert t1.loc[("Return (reward) model", "Parameters")].astype(int).tolist() == [441, 441, 5497, 5761]
    assert t1.loc[("Return (reward) model", "Kernel size K")].astype(int).tolist() == [7, 1, 7, 1]
    md = table1_markdown(tables.table1(load_dir(runs / "copy_memory", progress=False).runs))
    assert (
        "| Neurons per layer | 4 (10) |" in md
        and "| Number of layers L | 2 (2) |" in md
        and "| Parameters | 441 (441) |" in md
    )


def test_report_lists_runs_seeds_and_bad_logs(produced):
    runs, out = produced
    text = (out / "report.md").read_text()
    for fig in ("figure2.png", "figure3.png", "figure4.png"):
        assert f"]({fig})" in text
    for log in runs.rglob("log.mcap"):
        if log.parent.parent.name != "broken":
            assert log.parent.relative_to(runs).as_posix() in text
    for name in ("empty", "foreign"):
        assert f"bad (left out): `broken/{name}/log.mcap`" in text  # paths relative to the folder analysed
    assert "truncated (read in part): `broken/killed/log.mcap`" in text
    assert str(runs) not in text.split("\n", 3)[3]  # beyond the header naming the folder, no machine path
    assert "log.incomplete-1.mcap" in text
    assert "pendulum_xy / no_memory: no runs" in text  # the one line saying why the claims are not shown
    assert "## The paper's claims beside ours" in text and "| claim |" not in text
    assert "missing: copy_memory / true_return: seeds 2 missing" in text
    assert "missing: pendulum_xy / no_memory" not in text  # a condition never run is not a missing seed
    runs_csv = pd.read_csv(out / "runs.csv")
    assert len(runs_csv) == 10  # the 9 good runs and the truncated one
    assert (
        not runs_csv["path"].str.startswith("/").any() and runs_csv["path"].str.endswith("/log.mcap").all()
    )  # relative to the folder analysed
    assert runs_csv.set_index("run").loc["broken/killed", "status"] == "truncated"
    assert (runs_csv.drop(runs_csv.index[runs_csv["run"] == "broken/killed"])["status"] == "complete").all()
    bad = pd.read_csv(out / "bad_logs.csv")
    assert len(bad) == 3
    assert set(bad["path"]) == {"broken/empty/log.mcap", "broken/foreign/log.mcap", "broken/killed/log.mcap"}
    assert not runs_csv["path"].str.startswith("/").any() and str(runs) not in (out / "bad_logs.csv").read_text()


def test_help_documents_every_option():
    res = subprocess.run(
        [sys.executable, "-m", "analysis.report", "--help"], cwd=ROOT, capture_output=True, text=True, timeout=60
    )
    assert res.returncode == 0
    for action in report.parser()._actions:
        for opt in action.option_strings:
            assert opt in res.stdout
        assert action.help and (action.help in " ".join(res.stdout.split()) or action.dest == "help")
    assert np.all([word in res.stdout for word in ("RUNS_DIR", "OUT_DIR")])
