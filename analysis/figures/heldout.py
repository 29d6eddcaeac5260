"""The return model on held-out eval episodes, drawn: predicted against true return (`analysis.metrics.heldout`)."""

from __future__ import annotations

import pandas as pd

from analysis.figures import paper as figures


def scatter_figure(scatter: pd.DataFrame, styles):
    """Predicted against true return of the last generation's eval episodes, a panel per task."""
    tasks = sorted(scatter["task"].unique()) if len(scatter) else ["(no eval predictions)"]
    fig, axes = figures._panels(1, len(tasks))
    for ax, task in zip(axes[0], tasks):
        sub = scatter[scatter["task"] == task] if len(scatter) else scatter
        if sub.empty:
            figures._empty(
                ax, "no eval episodes with a predicted return\n(logs from before they were kept, or no model)"
            )
            continue
        for group in figures.ordered_groups(sub):
            c = sub[sub["group"] == group]
            st = styles[(task, group)]
            ax.scatter(
                c["true_return"],
                c["predicted_return"],
                s=12,
                alpha=0.7,
                color=st.colour,
                label=f"{st.label}: {len(c)} episodes, {figures._runs(c['run'].nunique())}",
            )
        ax.set_title(f"{figures.task_title(task)}: last generation's eval episodes")
        ax.set_xlabel("true return")
        ax.set_ylabel("predicted return")
        ax.grid(alpha=0.3)
        figures._legend_below(ax)
    fig.suptitle("Return model on held-out eval episodes: predicted against true return", fontsize=10)
    fig.tight_layout()
    return fig
