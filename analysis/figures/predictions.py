"""The return model on held-out eval episodes, centred per run: predicted against true return, each minus
its run's mean (`analysis.metrics.robust.centred`). The Bradley-Terry loss sees only differences of
returns, so each run's model has its own offset; pooled raw, the offsets smear the runs into one cloud.
Centred, the scatter shows what a model can get right: how predictions move with the true return
within a run: the report's `eval_predictions`."""

from __future__ import annotations

import pandas as pd

from analysis.figures import panels
from analysis.metrics.order import ordered_groups
from analysis.metrics.robust import centred

TITLE = "Return model on held-out eval episodes: predicted against true return, each centred on its run's means"


def centred_scatter_figure(scatter: pd.DataFrame, styles):
    """scatter: `analysis.metrics.heldout.eval_scatter` output; one panel per task, one colour per group."""
    data = centred(scatter)
    tasks = sorted(data["task"].unique()) if len(data) else ["(no eval predictions)"]
    fig, axes = panels.panels(1, len(tasks))
    for ax, task in zip(axes[0], tasks):
        sub = data[data["task"] == task] if len(data) else data
        if sub.empty:
            panels.empty(ax, "no eval episodes with a predicted return\n(logs from before they were kept, or no model)")
            continue
        for group in ordered_groups(sub):
            c = sub[sub["group"] == group]
            st = styles[(task, group)]
            ax.scatter(
                c["true_centred"],
                c["predicted_centred"],
                s=12,
                alpha=0.7,
                color=st.colour,
                label=f"{st.label}: {len(c)} episodes, {panels.runs_label(c['run'].nunique())}",
            )
        ax.axhline(0, color="0.6", lw=0.8)
        ax.axvline(0, color="0.6", lw=0.8)
        ax.set_title(f"{panels.task_title(task)}: last generation's eval episodes")
        ax.set_xlabel("true return - its run's mean")
        ax.set_ylabel("predicted return - its run's mean")
        ax.grid(alpha=0.3)
        panels.legend_below(ax)
    fig.suptitle(TITLE, fontsize=10)
    fig.tight_layout()
    return fig
