"""Figures 2 and 4 and the centred eval predictions, checked by the data read back from the matplotlib objects."""

import matplotlib.colors
import numpy as np
import pandas as pd
import pytest

from analysis.figures import paper as figures
from analysis.figures.predictions import centred_scatter_figure
from analysis.figures.styles import style
from analysis.metrics import paper as metrics
from analysis.metrics import robust

CONDS = {"true_return": (None, 4), "return_model": (7, 4), "no_memory": (None, 1)}
STYLES = {(t, c): style(c, k, h) for t in ("copy_memory", "pendulum_xy") for c, (k, h) in CONDS.items()}


def _gens(task, condition, seed, values):
    n = len(values)
    return pd.DataFrame(
        {
            "run": f"{task}/{condition}/{seed}",
            "task": task,
            "condition": condition,
            "group": condition,
            "seed": seed,
            "generation": np.arange(n),
            "episodes": 32 * (np.arange(n) + 1),
            "mean_best8": values,
        }
    )


def _curves(n=3125):
    frames = []
    for seed in range(4):
        frames.append(_gens("copy_memory", "true_return", seed, np.full(n, -0.1 - 0.01 * seed)))
        stuck = np.full(n, -8.0) if seed == 3 else np.full(n, -0.5)  # one stuck run drags the mean below -2
        frames.append(_gens("copy_memory", "return_model", seed, stuck))
        frames.append(_gens("copy_memory", "no_memory", seed, -1.6 + 0.05 * np.sin(np.arange(n) + seed)))
    return metrics.curves(pd.concat(frames, ignore_index=True), median=True)


def _line(ax, label_start):
    (line,) = [ln for ln in ax.get_lines() if ln.get_label().startswith(label_start)]
    return line


def test_figure2_draws_the_median_and_shows_copy_memorys_band():
    curves = _curves()
    rm = curves[curves["condition"] == "return_model"]
    assert rm["mean"].iloc[-1] == pytest.approx(-2.375) and rm["median"].iloc[-1] == pytest.approx(-0.5)
    fig = figures.figure2(curves, STYLES)
    ax = fig.axes[0]
    assert ax.get_ylim() == pytest.approx((-2.0, 0.05))  # the -2 ... 0 band, not stretched to the stuck run
    main = _line(ax, "return_model")
    np.testing.assert_allclose(main.get_ydata(), rm["median"])  # the labelled line is the median
    assert any(np.allclose(ln.get_ydata(), rm["mean"]) and ln.get_linewidth() < 1 for ln in ax.get_lines())
    edge = [ln for ln in ax.get_lines() if ln.get_marker() == "v" and len(ln.get_xdata())]
    assert len(edge) == 1 and np.all(edge[0].get_ydata() == -2.0)  # the clipped mean marked at the lower edge
    assert any("clipped" in t.get_text() for t in ax.get_legend().get_texts())


def test_figure2_memoryless_line_has_its_own_colour_and_a_readable_dash():
    fig = figures.figure2(_curves(), STYLES)
    ax = fig.axes[0]
    memoryless, true = _line(ax, "no_memory"), _line(ax, "true_return")
    assert matplotlib.colors.to_hex(memoryless.get_color()) != matplotlib.colors.to_hex(true.get_color())
    assert memoryless.get_linestyle() == "--" and true.get_linestyle() == "-"
    offset, dashes = memoryless._unscaled_dash_pattern
    assert dashes is not None and dashes[0] >= 5  # long dashes
    assert len(memoryless.get_xdata()) <= figures.DASHED_POINTS + 1  # thinned: dashes survive 2,000 points
    assert len(true.get_xdata()) > 1000


def _prefs(seed, n, wrong):
    """n preferences of one run, `wrong` of them mispredicted (label first, prob_first 0.2)."""
    p = np.where(np.arange(n) < wrong, 0.2, 0.9)
    return pd.DataFrame(
        {
            "run": f"copy_memory/return_model/{seed}",
            "task": "copy_memory",
            "condition": "return_model",
            "group": "return_model",
            "seed": seed,
            "generation": 0,
            "label": "first",
            "prob_first": p,
        }
    )


def test_figure4_bar_is_the_mean_of_the_runs_within_their_iqr():
    # error rates per run 0.1, 0.1, 0.2, 0.6; the last run asked 1,000 queries, the others 100
    prefs = pd.concat(
        [_prefs(0, 100, 10), _prefs(1, 100, 10), _prefs(2, 100, 20), _prefs(3, 1000, 600)], ignore_index=True
    )
    models = pd.DataFrame(columns=["run", "task", "condition", "group", "seed", "loss"])
    table = robust.model_metrics(prefs, models)
    row = table.iloc[0]
    assert row["mean"] == pytest.approx(0.25) and row["pooled_mean"] == pytest.approx(640 / 1300)
    assert (row["q25"], row["median"], row["q75"]) == pytest.approx((0.1, 0.15, 0.3))
    fig = figures.figure4(table, {("copy_memory", "return_model"): STYLES[("copy_memory", "return_model")]})
    ax = fig.axes[0]
    (bar,) = ax.patches
    assert bar.get_height() == pytest.approx(0.25)
    segments = [seg for coll in ax.collections for seg in coll.get_segments()]
    whisker = next(s for s in segments if s[0][0] == s[1][0])  # the vertical one
    low, high = sorted([whisker[0][1], whisker[1][1]])
    assert (low, high) == pytest.approx((0.1, 0.3)) and low <= bar.get_height() <= high


def test_eval_predictions_are_centred_per_run():
    scatter = pd.DataFrame(
        {
            "run": ["a", "a", "b", "b"],
            "task": "pendulum_xy",
            "condition": "return_model",
            "group": "return_model",
            "seed": [0, 0, 1, 1],
            "predicted_return": [100.0, 110.0, -50.0, -30.0],  # each run's own offset
            "true_return": [-300.0, -200.0, -310.0, -210.0],
        }
    )
    c = robust.centred(scatter)
    np.testing.assert_allclose(c["predicted_centred"], [-5, 5, -10, 10])
    np.testing.assert_allclose(c["true_centred"], [-50, 50, -50, 50])
    fig = centred_scatter_figure(scatter, {("pendulum_xy", "return_model"): STYLES[("pendulum_xy", "return_model")]})
    (points,) = fig.axes[0].collections
    np.testing.assert_allclose(points.get_offsets(), c[["true_centred", "predicted_centred"]].to_numpy())
