"""Figures 2-4 of the paper, drawn from the metric tables of `analysis.metrics.paper` (matplotlib, Agg).

figure2  mean-of-best-8 return against training episodes, one panel per task, one line per
         group (a condition with its settings, `analysis.tables.groups`): median (thick) and mean (thin)
         over seeds, IQR shaded; the memoryless policy dashed in its own colour; Copy Memory's view
         held to -2 ... 0 with clipped stretches marked at the lower edge
figure3  calibration curves (confidence against fraction correct) per task, one per model group
figure4  error rate and training loss per model group: the mean of the runs' own means (bars), the IQR
         between runs (whiskers) and their median (dot)
"""

from __future__ import annotations

import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from analysis.figures.panels import empty, legend_below, panels, runs_label, task_title
from analysis.figures.styles import Style
from analysis.metrics.order import ordered_groups

VIEWS = {
    "copy_memory": (-2.0, 0.05)
}  # y range per task: Copy Memory's -2 ... 0 band; lines below are clipped and marked
MEMORYLESS_COLOUR = "0.25"  # the memoryless policy's own colour (its K and N/A share the true return's green)
DASHES = (0, (6, 3))  # a dash pattern long enough to read on a noisy curve
DASHED_POINTS = 150  # a dashed curve is drawn through at most about this many of its points
CLIP_MARKERS = 12  # markers at most per clipped line


def _figure2_style(st: Style, colours_taken: set[str]) -> tuple[str, object, float]:
    """(colour, linestyle, line width): a dashed (memoryless) line takes its own colour when another
    line of the panel has its colour, and a dash pattern that survives dense data."""
    if st.linestyle != "--":
        return st.colour, st.linestyle, 1.6
    return (MEMORYLESS_COLOUR if st.colour in colours_taken else st.colour), DASHES, 1.4


def _thin(c: pd.DataFrame, points: int) -> pd.DataFrame:
    step = max(1, int(np.ceil(len(c) / points)))
    return c.iloc[::step] if step > 1 else c


def _mark_clipped(ax, c: pd.DataFrame, x: str, centres: list[str], low: float, colour) -> bool:
    """Down-pointing markers at the lower edge where a line (median or mean) lies below the view; True if any."""
    below = c[c[centres].min(axis=1) < low]
    if below.empty:
        return False
    below = below.iloc[np.unique(np.linspace(0, len(below) - 1, min(CLIP_MARKERS, len(below))).astype(int))]
    ax.plot(below[x], np.full(len(below), low), "v", color=colour, ms=4, clip_on=False, zorder=5)
    return True


def _figure2_key(ax, robust: bool, clipped_at: float | None) -> None:
    """Legend entries for what the line widths and the edge markers mean."""
    if robust:
        ax.plot([], [], color="0.3", lw=1.6, label="thick: median over seeds")
        ax.plot([], [], color="0.3", lw=0.6, label="thin: mean over seeds")
    if clipped_at is not None:
        ax.plot(
            [],
            [],
            "v",
            color="0.3",
            ms=4,
            label=f"at the lower edge: the median or the mean is below {clipped_at:g} there (clipped)",
        )


def figure2(curves: pd.DataFrame, styles: dict[tuple[str, str], Style], x: str = "episodes", note: str = "") -> Figure:
    """curves: `analysis.metrics.paper.curves(..., median=True)` output (task, condition, group, x, mean, median, q25, q75,
    runs) of mean_best8. Thick: the median over seeds (within its IQR band by construction); thin: the mean
    (which one stuck run can pull out of the band); shaded: the IQR. Without a median column: the mean alone."""
    tasks = sorted(curves["task"].unique()) or ["(no runs)"]
    fig, axes = panels(1, len(tasks), extra_height=1.6)
    robust = "median" in curves
    centre = "median" if robust else "mean"
    for ax, task in zip(axes[0], tasks):
        sub = curves[curves["task"] == task]
        if sub.empty:
            empty(ax, "no runs")
            continue
        groups = ordered_groups(sub)
        solid = {styles[(task, g)].colour for g in groups if styles[(task, g)].linestyle != "--"}
        view, clipped = VIEWS.get(task), False
        for group in groups:
            c, st = sub[sub["group"] == group], styles[(task, group)]
            colour, ls, lw = _figure2_style(st, solid)
            drawn = _thin(c, DASHED_POINTS) if ls == DASHES else c
            label = f"{st.label}, {runs_label(int(c['runs'].max()))}"
            ax.plot(drawn[x], drawn[centre], color=colour, linestyle=ls, lw=lw, label=label)
            if robust:
                ax.plot(drawn[x], drawn["mean"], color=colour, linestyle=ls, lw=0.6, alpha=0.8)
            ax.fill_between(c[x], c["q25"], c["q75"], color=colour, alpha=0.2, lw=0)
            clipped |= view is not None and _mark_clipped(ax, c, x, [centre, "mean"], view[0], colour)
        if view is not None:
            ax.set_ylim(*view)
        _figure2_key(ax, robust, view[0] if clipped else None)
        ax.set_title(task_title(task))
        ax.set_xlabel("training episodes")
        ax.set_ylabel("mean-of-best-8 return")
        ax.grid(alpha=0.3)
        legend_below(ax, shaded="interquartile range between seeds")
    what = "median (thick) and mean (thin) over seeds" if robust else "mean over seeds"
    fig.suptitle(f"Figure 2: return over training ({what}, IQR shaded)" + note, fontsize=10)
    fig.tight_layout()
    return fig


def lines(
    curves: pd.DataFrame, styles: dict[tuple[str, str], Style], ylabel: str, title: str, x: str = "episodes"
) -> Figure:
    """One panel per task, one line per group (mean over seeds) with its IQR shaded, against `x`."""
    tasks = sorted(curves["task"].unique()) or ["(no runs)"]
    fig, axes = panels(1, len(tasks))
    for ax, task in zip(axes[0], tasks):
        sub = curves[curves["task"] == task]
        if sub.empty:
            empty(ax, "no runs")
            continue
        for group in ordered_groups(sub):
            c = sub[sub["group"] == group]
            st = styles[(task, group)]
            n = int(c["runs"].max())
            ax.plot(
                c[x], c["mean"], color=st.colour, linestyle=st.linestyle, lw=1.3, label=f"{st.label}, {runs_label(n)}"
            )
            ax.fill_between(c[x], c["q25"], c["q75"], color=st.colour, alpha=0.2, lw=0)
        ax.set_title(task_title(task))
        ax.set_xlabel("training episodes")
        ax.set_ylabel(ylabel)
        ax.grid(alpha=0.3)
        legend_below(ax, shaded="interquartile range between seeds")
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    return fig


def figure3(calibration: pd.DataFrame, styles: dict[tuple[str, str], Style]) -> Figure:
    """calibration: `metrics.calibration` output (task, condition, runs, bin, n, confidence, accuracy)."""
    tasks = sorted(calibration["task"].unique()) or ["(no model runs)"]
    fig, axes = panels(1, len(tasks))
    for ax, task in zip(axes[0], tasks):
        sub = calibration[calibration["task"] == task]
        if sub.empty:
            empty(ax, "no model runs")
            continue
        ax.plot([0.5, 1.0], [0.5, 1.0], color="0.6", ls=":", lw=1, label="calibrated")
        for group in ordered_groups(sub):
            c = sub[sub["group"] == group]
            st = styles[(task, group)]
            n_lo, n_hi = int(c["n"].min()), int(c["n"].max())
            per_bin = f"{n_lo}" if n_lo == n_hi else f"{n_lo}-{n_hi}"
            ax.plot(
                c["confidence"],
                c["accuracy"],
                marker="o",
                ms=3,
                color=st.colour,
                lw=1.2,
                label=f"{st.label}: {int(c['n'].sum())} predictions, {len(c)} bins of {per_bin}, {runs_label(int(c['runs'].iloc[0]))}",
            )
        ax.set_xlim(0.49, 1.01)
        ax.set_ylim(0.0, 1.02)
        ax.set_title(task_title(task))
        ax.set_xlabel("confidence max(p, 1 - p)")
        ax.set_ylabel("fraction correct")
        ax.grid(alpha=0.3)
        legend_below(ax)
    n_bins = int(calibration.groupby(["task", "group"]).size().max()) if len(calibration) else 0
    fig.suptitle(f"Figure 3: calibration ({n_bins} equal-count bins, all runs of a group)", fontsize=10)
    fig.tight_layout()
    return fig


METRIC_TITLES = {"error_rate": "error rate (1 - accuracy)", "loss": "training loss"}


def figure4(model_metrics: pd.DataFrame, styles: dict[tuple[str, str], Style]) -> Figure:
    """model_metrics: `analysis.metrics.robust.model_metrics` output (task, condition, group, metric, mean,
    median, q25, q75, runs): every statistic over the runs' own means."""
    tasks = sorted(model_metrics["task"].unique()) or ["(no model runs)"]
    metrics = [m for m in METRIC_TITLES if m in set(model_metrics["metric"])] or list(METRIC_TITLES)
    fig, axes = panels(len(metrics), len(tasks))
    for i, metric in enumerate(metrics):
        for j, task in enumerate(tasks):
            ax = axes[i, j]
            sub = model_metrics[(model_metrics["task"] == task) & (model_metrics["metric"] == metric)]
            if sub.empty:
                empty(ax, "no model runs")
                continue
            conditions = ordered_groups(sub)
            for k, condition in enumerate(conditions):
                _bar(ax, k, sub[sub["group"] == condition].iloc[0], styles[(task, condition)])
            ax.set_xticks(range(len(conditions)), [styles[(task, c)].short for c in conditions], fontsize=8)
            ax.set_title(f"{task_title(task)}: {METRIC_TITLES[metric]}", fontsize=9)
            ax.set_xlabel("condition")
            ax.set_ylabel(METRIC_TITLES[metric])
            ax.set_xlim(-0.6, len(conditions) - 0.4)  # the bars fill the panel; each value label sits above its bar
            ax.margins(y=0.1)  # room for the value labels under the title
            ax.grid(alpha=0.3, axis="y")
    fig.suptitle(
        "Figure 4: bars: mean of the runs' own means; whiskers: interquartile range between the runs (2+ runs); "
        "white dot: their median",
        fontsize=10,
    )
    fig.tight_layout()
    return fig


def _bar(ax, k: int, row: pd.Series, st: Style) -> None:
    """One group's bar (the mean of its runs' means), whiskers (their IQR) and median dot, labelled."""
    ax.bar(k, row["mean"], width=0.6, color=st.colour, alpha=0.85, label=st.label)
    top = row["mean"]
    if row["runs"] > 1 and np.isfinite(row["q25"]):
        ax.vlines(k, row["q25"], row["q75"], color="black", lw=1)
        ax.hlines([row["q25"], row["q75"]], k - 0.08, k + 0.08, color="black", lw=1)
        top = max(top, row["q75"])
    if "median" in row and np.isfinite(row["median"]):
        ax.plot(k, row["median"], "o", ms=4, mfc="white", mec="black", mew=0.8, zorder=5)
    ax.annotate(
        f"{row['mean']:.3f}", (k, top), xytext=(0, 3), textcoords="offset points", ha="center", va="bottom", fontsize=7
    )
