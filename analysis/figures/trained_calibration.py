"""Figure 3 on fresh and on trained pairs, drawn (`analysis.metrics.trained_calibration`)."""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from analysis.metrics.trained_calibration import expected_calibration_error


def plot(curves: pd.DataFrame, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    tasks = sorted(curves["task"].unique())
    fig, axes = plt.subplots(1, len(tasks), figsize=(4.5 * len(tasks), 4), squeeze=False)
    for ax, task in zip(axes[0], tasks):
        for (cond, which), g in curves[curves["task"] == task].groupby(["condition", "set"]):
            ax.plot(
                g["confidence"],
                g["accuracy"],
                "o-" if which == "fresh" else "s--",
                ms=3,
                label=f"{cond}, {which} (ECE {expected_calibration_error(g):.3f})",
            )
        ax.plot([0.5, 1], [0.5, 1], ":", color="grey", lw=1)
        ax.set(title=task, xlabel="confidence", ylabel="fraction correct", xlim=(0.5, 1), ylim=(0.3, 1.02))
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
