"""A report says what it was given: one run, a partial grid and the whole grid; curves smoothed on
defaults; the figures' room (Figure 4 without empty space, feedback_final's markers inside)."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest
from helpers import compose_run, messages

from analysis.figures import paper as figures
from analysis.figures import settings as feedback
from analysis.figures.styles import styles
from analysis.metrics.final import describe
from analysis.report import command as report
from analysis.report import results
from analysis.tables.dataset import load_dir
from pbrl.loop import run


@pytest.mark.slow
def test_a_report_of_one_run_starts_with_what_it_achieved(runs_dir, tmp_path):
    log = runs_dir / "copy_memory" / "return_model" / "seed1" / "log.mcap"
    assert report.main([str(log), "-o", str(tmp_path / "out"), "--no-progress", "--formats", "png"]) == 0
    text = (tmp_path / "out" / "report.md").read_text()
    sections = [line for line in text.splitlines() if line.startswith("## ")]
    assert sections[:2] == ["## What the runs achieved", "## The paper's claims beside ours"]
    assert "Not shown: the claims compare" in text and "| claim |" not in text and "no runs |" not in text
    assert "- missing:" not in text  # nothing was meant to be there that is not
    achieved = pd.read_csv(tmp_path / "out" / "achieved.csv")
    _, msgs = messages(log)
    gens = [g["mean_best8"] for g in msgs["/generation"]]
    row = achieved.iloc[0]
    assert len(achieved) == 1 and row["group"] == "return_model" and row["runs"] == 1
    assert row["final_mean"] == pytest.approx(np.mean(gens[-100:]))  # 20 generations: all of them
    assert row["preferences"] == len(msgs["/preference"]) and 0 < row["accuracy"] <= 1 and row["wall_s"] > 0
    assert describe(100) in text
    assert not (tmp_path / "out" / "claims.csv").exists()


@pytest.fixture(scope="module")
def grid(tmp_path_factory):
    """The paper grid in miniature: both tasks x the four conditions, one seed, 3 generations each."""
    root = tmp_path_factory.mktemp("grid")
    for task in ("copy_memory", "pendulum_xy"):
        for condition in ("return_model", "reward_model", "true_return", "no_memory"):
            run(
                compose_run([f"task={task}", f"condition={condition}", "budget.episodes=96"]),
                root / task / condition / "seed0",
            )
    return root


@pytest.mark.slow
def test_the_claims_appear_when_the_grid_has_the_runs_they_need(grid, tmp_path):
    assert (
        report.main(
            [str(grid), "-o", str(tmp_path / "out"), "--no-progress", "--formats", "png", "--final-generations", "2"]
        )
        == 0
    )
    text = (tmp_path / "out" / "report.md").read_text()
    assert "| section | claim | paper | pbrl | n | effect | ci_low | ci_high | p | verdict | note |" in text
    assert "Not shown" not in text
    claims = pd.read_csv(tmp_path / "out" / "claims.csv")
    assert len(claims) >= 17 and describe(2) in text
    # the flag changed every final: the achieved table's is the mean of the last 2 generations
    _, msgs = messages(grid / "copy_memory" / "true_return" / "seed0" / "log.mcap")
    achieved = pd.read_csv(tmp_path / "out" / "achieved.csv").set_index(["task", "group"])
    assert achieved.loc[("copy_memory", "true_return"), "final_mean"] == pytest.approx(
        np.mean([g["mean_best8"] for g in msgs["/generation"]][-2:])
    )


def test_long_runs_are_smoothed_by_default():
    def gens(n):
        return pd.DataFrame({"run": "r", "generation": np.arange(n)})

    assert (
        results.auto_smooth(gens(300)) == 1
        and results.auto_smooth(gens(301)) == 4
        and results.auto_smooth(gens(3125)) == 32
    )
    assert report.parser().parse_args(["x", "-o", "y"]).smooth is None  # auto
    assert report.parser().parse_args(["x", "-o", "y", "--smooth", "1"]).smooth == 1  # the raw curves on request


def _bars_fill_the_panel(ax) -> None:
    bars = ax.patches
    lo, hi = ax.get_xlim()
    left = min(b.get_x() for b in bars) - lo
    right = hi - max(b.get_x() + b.get_width() for b in bars)
    assert left == pytest.approx(right) and left < 0.5  # no panel-wide empty space beside the bars
    y_top = ax.get_ylim()[1]
    for text in ax.texts:
        assert text.xy[0] == pytest.approx(round(text.xy[0])) and text.xy[1] <= y_top  # each value above its own bar


def test_figure4_has_no_empty_space(runs_dir):
    from analysis.metrics import paper as metrics

    ds = load_dir(runs_dir / "copy_memory", progress=False)
    fig = figures.figure4(metrics.model_metrics(ds.preferences, ds.models), styles(ds.identity))
    for ax in fig.axes:
        _bars_fill_the_panel(ax)


def test_feedback_final_markers_stay_inside_the_axes():
    final = pd.DataFrame(
        {"task": "t", "variant": ["a", "b"], "final_mean": [1.0, 2.0], "final_q25": [0.5, 1.5], "final_q75": [1.5, 2.5]}
    )
    per_run = pd.DataFrame({"task": "t", "variant": ["a", "a", "b", "b"], "final": [0.0, 1.5, 2.0, 3.0]})
    fig = feedback.final_figure(final, per_run, describe(100))
    ax = fig.axes[0]
    fig.canvas.draw()
    box = ax.get_window_extent()
    for line in ax.lines:
        for x, y in line.get_xydata():
            px, py = ax.transData.transform((x, y))
            half = line.get_markersize() / 2 * fig.dpi / 72
            assert box.x0 + half <= px <= box.x1 - half and box.y0 + half <= py <= box.y1 - half, (x, y)
    assert describe(100) in fig.get_suptitle()  # the caption states the definition in force
    assert math.isfinite(ax.get_ylim()[0])
