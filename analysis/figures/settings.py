"""Settings compared, drawn: each setting's final return, and return curves against effort
(tables of `analysis.metrics.settings` and `analysis.metrics.shapes`)."""

from __future__ import annotations

import numpy as np
import pandas as pd

from analysis.figures import panels
from analysis.metrics import final as finals


def _colours(variants_: list[str]) -> dict[str, tuple]:
    cmap = panels.colour_map(len(variants_))
    return {v: cmap(i % cmap.N) for i, v in enumerate(variants_)}


def final_figure(final: pd.DataFrame, per_run: pd.DataFrame, definition: str = finals.describe()):
    """Per task (a panel each, stacked): each variant's final return on its own row, labelled at the
    left where a long setting's name has room, a dot per seed, the mean (square) and IQR over seeds (bar;
    the mean lies outside it when a seed is far from the rest)."""
    tasks = sorted(final["task"].unique())
    rows = max((int((final["task"] == t).sum()) for t in tasks), default=1)
    longest = max((len(str(v)) for v in final["variant"]), default=10)
    fig, axes = panels.panels(len(tasks), 1, extra_height=0.6, panel=(6.0 + 0.06 * longest, 0.9 + 0.32 * rows))
    for ax, task in zip(axes[:, 0], tasks):
        f = final[final["task"] == task].reset_index(drop=True)
        col = _colours(list(f["variant"]))
        for i, row in f.iterrows():
            c = col[row["variant"]]
            # the bar is drawn on its own, not as the mean's error bar: one far-off seed puts the mean outside the IQR
            ax.hlines(i, row["final_q25"], row["final_q75"], color=c, lw=1.5)
            ax.plot([row["final_q25"], row["final_q75"]], [i, i], "|", color=c, ms=8)
            ax.plot([row["final_mean"]], [i], "s", color=c, ms=6)
            seeds = per_run[(per_run["task"] == task) & (per_run["variant"] == row["variant"])]["final"]
            ax.plot(seeds, np.full(len(seeds), i) + 0.2, ".", color=c, alpha=0.6)
        ax.set_yticks(range(len(f)), f["variant"], fontsize=8)
        ax.set_ylim(len(f) - 0.4, -0.6)  # the first setting on top; its seed dots inside the frame
        ax.margins(x=0.05)  # the highest and lowest dots too
        ax.set_title(panels.task_title(task))
        ax.set_xlabel("final mean-of-best-8 return")
        ax.grid(alpha=0.3)
    fig.suptitle(
        f"Final return per setting: mean over seeds (square), interquartile range (bar), seeds (dots)\n{definition}",
        fontsize=10,
    )
    fig.tight_layout()
    return fig


def curves_figure(curves: pd.DataFrame, x: str, xlabel: str):
    tasks = sorted(curves["task"].unique())
    fig, axes = panels.panels(1, len(tasks))
    for ax, task in zip(axes[0], tasks):
        sub = curves[curves["task"] == task]
        col = _colours(sorted(sub["variant"].unique()))
        for variant, c in sub.groupby("variant", sort=True):
            ax.plot(
                c[x],
                c["mean"],
                color=col[variant],
                lw=1.2,
                label=f"{variant} ({panels.runs_label(int(c['runs'].max()))})",
            )
            ax.fill_between(c[x], c["q25"], c["q75"], color=col[variant], alpha=0.15, lw=0)
        ax.set_title(panels.task_title(task))
        ax.set_xlabel(xlabel)
        ax.set_ylabel("mean-of-best-8 return")
        ax.grid(alpha=0.3)
        panels.legend_below(ax, shaded="interquartile range between seeds")
    fig.suptitle(f"Return against {xlabel} (mean over seeds)", fontsize=10)
    fig.tight_layout()
    return fig
