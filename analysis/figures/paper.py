"""Figures 2-4 of the paper, drawn from the metric tables of `analysis.metrics.paper` (matplotlib, Agg).

figure2  mean-of-best-8 return against training episodes, one panel per task, one line per
         group (a condition with its settings, `analysis.tables.groups`): mean over seeds, IQR shaded
figure3  calibration curves (confidence against fraction correct) per task, one per model group
figure4  error rate and training loss per model group: pooled mean bars, IQR between seeds
"""

from __future__ import annotations

from pathlib import Path

import matplotlib
import matplotlib.patches

matplotlib.use("Agg")
matplotlib.rcParams["text.parse_math"] = False  # labels come from logs: `$...$` in them is text, not mathtext
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from analysis.figures.styles import Style  # noqa: E402
from analysis.metrics.order import ordered_groups  # noqa: E402
from pbrl.tasks.registry import BUILTIN  # noqa: E402

TASK_TITLES = {name: task.title for name, task in BUILTIN.items()}  # the task registry's (pbrl/tasks/registry.py)
PANEL = (5.0, 3.6)  # inches per panel


def task_title(task: str) -> str:
    """The registry's title of a built-in task; a gymnasium task's name as its runs logged it."""
    return TASK_TITLES.get(task, task)


def _panels(n_rows: int, n_cols: int, **kw) -> tuple[Figure, np.ndarray]:
    fig, axes = plt.subplots(n_rows, n_cols, figsize=(PANEL[0] * n_cols, PANEL[1] * n_rows), squeeze=False, **kw)
    return fig, axes


def _runs(n: int) -> str:
    return f"{n} run" + "s" * (n != 1)


def _legend_below(ax, shaded: str | None = None) -> None:
    """The panel's legend under its axes, where it cannot cover a curve; `shaded` names the band."""
    handles, labels = ax.get_legend_handles_labels()
    if shaded:
        handles.append(matplotlib.patches.Patch(color="0.5", alpha=0.25, lw=0))
        labels.append(f"shaded: {shaded}")
    if handles:
        ax.legend(handles, labels, fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.3), ncol=1, frameon=False)


def _empty(ax, text: str) -> None:
    ax.text(0.5, 0.5, text, ha="center", va="center", transform=ax.transAxes, color="0.4")
    ax.set_xticks([]), ax.set_yticks([])


def figure2(curves: pd.DataFrame, styles: dict[tuple[str, str], Style], x: str = "episodes", note: str = "") -> Figure:
    """curves: `metrics.curves` output (task, condition, group, x, mean, q25, q75, runs) of mean_best8."""
    return lines(
        curves,
        styles,
        "mean-of-best-8 return",
        "Figure 2: return over training (mean over seeds, IQR shaded)" + note,
        x,
    )


def lines(
    curves: pd.DataFrame, styles: dict[tuple[str, str], Style], ylabel: str, title: str, x: str = "episodes"
) -> Figure:
    """One panel per task, one line per group (mean over seeds) with its IQR shaded, against `x`."""
    tasks = sorted(curves["task"].unique()) or ["(no runs)"]
    fig, axes = _panels(1, len(tasks))
    for ax, task in zip(axes[0], tasks):
        sub = curves[curves["task"] == task]
        if sub.empty:
            _empty(ax, "no runs")
            continue
        for group in ordered_groups(sub):
            c = sub[sub["group"] == group]
            st = styles[(task, group)]
            n = int(c["runs"].max())
            ax.plot(c[x], c["mean"], color=st.colour, linestyle=st.linestyle, lw=1.3, label=f"{st.label}, {_runs(n)}")
            ax.fill_between(c[x], c["q25"], c["q75"], color=st.colour, alpha=0.2, lw=0)
        ax.set_title(task_title(task))
        ax.set_xlabel("training episodes")
        ax.set_ylabel(ylabel)
        ax.grid(alpha=0.3)
        _legend_below(ax, shaded="interquartile range between seeds")
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    return fig


def figure3(calibration: pd.DataFrame, styles: dict[tuple[str, str], Style]) -> Figure:
    """calibration: `metrics.calibration` output (task, condition, runs, bin, n, confidence, accuracy)."""
    tasks = sorted(calibration["task"].unique()) or ["(no model runs)"]
    fig, axes = _panels(1, len(tasks))
    for ax, task in zip(axes[0], tasks):
        sub = calibration[calibration["task"] == task]
        if sub.empty:
            _empty(ax, "no model runs")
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
                label=f"{st.label}: {int(c['n'].sum())} predictions, {len(c)} bins of {per_bin}, {_runs(int(c['runs'].iloc[0]))}",
            )
        ax.set_xlim(0.49, 1.01)
        ax.set_ylim(0.0, 1.02)
        ax.set_title(task_title(task))
        ax.set_xlabel("confidence max(p, 1 - p)")
        ax.set_ylabel("fraction correct")
        ax.grid(alpha=0.3)
        _legend_below(ax)
    n_bins = int(calibration.groupby(["task", "group"]).size().max()) if len(calibration) else 0
    fig.suptitle(f"Figure 3: calibration ({n_bins} equal-count bins, all runs of a group)", fontsize=10)
    fig.tight_layout()
    return fig


METRIC_TITLES = {"error_rate": "error rate (1 - accuracy)", "loss": "training loss"}


def figure4(model_metrics: pd.DataFrame, styles: dict[tuple[str, str], Style]) -> Figure:
    """model_metrics: `metrics.model_metrics` output (task, condition, metric, mean, q25, q75, runs)."""
    tasks = sorted(model_metrics["task"].unique()) or ["(no model runs)"]
    metrics = [m for m in METRIC_TITLES if m in set(model_metrics["metric"])] or list(METRIC_TITLES)
    fig, axes = _panels(len(metrics), len(tasks))
    for i, metric in enumerate(metrics):
        for j, task in enumerate(tasks):
            ax = axes[i, j]
            sub = model_metrics[(model_metrics["task"] == task) & (model_metrics["metric"] == metric)]
            if sub.empty:
                _empty(ax, "no model runs")
                continue
            conditions = ordered_groups(sub)
            for k, condition in enumerate(conditions):
                row = sub[sub["group"] == condition].iloc[0]
                st = styles[(task, condition)]
                ax.bar(k, row["mean"], width=0.6, color=st.colour, alpha=0.85, label=st.label)
                top = row["mean"]
                if row["runs"] > 1 and np.isfinite(row["q25"]):
                    err = [[max(row["mean"] - row["q25"], 0.0)], [max(row["q75"] - row["mean"], 0.0)]]
                    ax.errorbar(k, row["mean"], yerr=err, fmt="none", ecolor="black", elinewidth=1, capsize=4)
                    top = max(top, row["q75"])
                ax.annotate(
                    f"{row['mean']:.3f}",
                    (k, top),
                    xytext=(0, 3),
                    textcoords="offset points",
                    ha="center",
                    va="bottom",
                    fontsize=7,
                )
            ax.set_xticks(range(len(conditions)), [styles[(task, c)].short for c in conditions], fontsize=8)
            ax.set_title(f"{task_title(task)}: {METRIC_TITLES[metric]}", fontsize=9)
            ax.set_xlabel("condition")
            ax.set_ylabel(METRIC_TITLES[metric])
            ax.set_xlim(-0.6, len(conditions) - 0.4)  # the bars fill the panel; each value label sits above its bar
            ax.margins(y=0.1)  # room for the value labels under the title
            ax.grid(alpha=0.3, axis="y")
    fig.suptitle(
        "Figure 4: mean over all records (bars); error bars: interquartile range of the seeds' means (2+ seeds)",
        fontsize=10,
    )
    fig.tight_layout()
    return fig


def save(
    fig: Figure, out_dir: Path, name: str, formats: tuple[str, ...] = ("png", "pdf"), dpi: int = 150
) -> list[Path]:
    """Write `name.<format>` for each format into out_dir; close the figure; return the paths."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = []
    for fmt in formats:
        path = out_dir / f"{name}.{fmt}"
        fig.savefig(path, dpi=dpi, bbox_inches="tight")  # legends sit below the axes
        paths.append(path)
    plt.close(fig)
    return paths
