"""The settings-compared figure (`analysis.figures.settings.final_figure`), checked from the drawn
matplotlib objects: every setting's name is inside the figure and clear of the others, and each
row's square is its mean, its bar the IQR, its dots the seeds."""

from __future__ import annotations

import numpy as np
import pandas as pd

from analysis.figures.settings import final_figure

NAMES = [  # the seven settings of results/noise: long names, as a grid of teachers gives them
    "return_model · equal (eps_equal=0.1)",
    "return_model · mistake (eps_mistake=0.1)",
    "return_model · mistake (eps_mistake=0.25)",
    "return_model · myopic (gamma=0.9)",
    "return_model · oracle",
    "return_model · stochastic (beta=1.0)",
    "reward_model · oracle",
]


def _tables():
    rng = np.random.default_rng(0)
    per_run = pd.DataFrame(
        [
            {"task": task, "variant": v, "seed": s, "final": float(rng.normal(-1.0 - i / 5, 0.2))}
            for task in ("copy_memory", "pendulum_xy")
            for i, v in enumerate(NAMES)
            for s in range(4)
        ]
    )
    g = per_run.groupby(["task", "variant"], sort=False)["final"]
    final = pd.DataFrame(
        {"final_mean": g.mean(), "final_q25": g.quantile(0.25), "final_q75": g.quantile(0.75)}
    ).reset_index()
    return final, per_run


def test_every_settings_name_is_inside_the_figure_and_clear_of_the_others():
    final, per_run = _tables()
    fig = final_figure(final, per_run)
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    width, height = fig.bbox.width, fig.bbox.height
    boxes = []
    for ax in fig.axes:
        labels = [t for t in ax.get_yticklabels() if t.get_text()]
        assert [t.get_text() for t in labels] == NAMES
        for t in labels:
            box = t.get_window_extent(renderer)
            assert box.x0 >= 0 and box.x1 <= width and box.y0 >= 0 and box.y1 <= height, t.get_text()
            boxes.append(box)
    for i, a in enumerate(boxes):
        for b in boxes[i + 1 :]:
            assert not a.overlaps(b)


def test_each_row_is_its_settings_mean_iqr_and_seeds():
    final, per_run = _tables()
    fig = final_figure(final, per_run)
    ax = fig.axes[0]
    task = final[final["task"] == "copy_memory"].reset_index(drop=True)
    squares = [line for line in ax.lines if line.get_marker() == "s"]
    dots = [line for line in ax.lines if line.get_marker() == "."]
    for i, row in task.iterrows():
        assert squares[i].get_xdata()[0] == row["final_mean"] and squares[i].get_ydata()[0] == i
        seeds = per_run[(per_run["task"] == "copy_memory") & (per_run["variant"] == row["variant"])]["final"]
        np.testing.assert_array_equal(np.sort(dots[i].get_xdata()), np.sort(seeds.to_numpy()))
    bars = [c.get_segments()[0] for c in ax.collections]  # one error bar per row, in row order
    for i, seg in enumerate(bars):
        np.testing.assert_allclose(sorted(seg[:, 0]), [task.loc[i, "final_q25"], task.loc[i, "final_q75"]])
        assert (seg[:, 1] == i).all()


def test_a_mean_outside_the_iqr_is_drawn_outside_its_bar():
    """One stuck seed of eight (the feedback_shapes sweep had one): the mean falls below the 25th
    percentile, which an error bar around the mean cannot draw (matplotlib refuses negative xerr)."""
    finals = [-0.1, -0.11, -0.12, -0.13, -0.14, -0.15, -0.16, -1.7]
    per_run = pd.DataFrame({"task": "copy_memory", "variant": "pairs 1/14", "seed": range(8), "final": finals})
    q25, q75, mean = np.quantile(finals, 0.25), np.quantile(finals, 0.75), np.mean(finals)
    assert mean < q25  # the case itself, by hand: -0.3263 < -0.1525
    final = pd.DataFrame(
        {
            "task": ["copy_memory"],
            "variant": ["pairs 1/14"],
            "final_mean": [mean],
            "final_q25": [q25],
            "final_q75": [q75],
        }
    )
    ax = final_figure(final, per_run).axes[0]
    (square,) = [line for line in ax.lines if line.get_marker() == "s"]
    assert square.get_xdata()[0] == mean
    (bar,) = [c.get_segments()[0] for c in ax.collections]
    np.testing.assert_allclose(sorted(bar[:, 0]), [q25, q75])
