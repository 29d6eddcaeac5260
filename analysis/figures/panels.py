"""What every figure of the analysis is drawn with: matplotlib set up for files (Agg; labels from
logs never parsed as mathtext), a grid of task panels, the task titles, the legend under a panel,
an empty panel's note, and saving (each format, then the figure closed)."""

from __future__ import annotations

import textwrap
from pathlib import Path

import matplotlib
import matplotlib.patches

matplotlib.use("Agg")
matplotlib.rcParams["text.parse_math"] = False  # labels come from logs: `$...$` in them is text, not mathtext
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from pbrl.tasks.registry import BUILTIN  # noqa: E402

TASK_TITLES = {name: task.title for name, task in BUILTIN.items()}  # the task registry's (pbrl/tasks/registry.py)
PANEL = (5.0, 3.6)  # inches per panel
LEGEND_WRAP = 80  # characters per legend line: a key of many settings stays about a panel wide


def task_title(task: str) -> str:
    """The registry's title of a built-in task; a gymnasium task's name as its runs logged it."""
    return TASK_TITLES.get(task, task)


def panels(
    n_rows: int, n_cols: int, extra_height: float = 0.0, panel: tuple[float, float] = PANEL, **kw
) -> tuple[Figure, np.ndarray]:
    """A figure of n_rows x n_cols panels of `panel` inches (plus `extra_height` inches for a key
    below); axes (n_rows, n_cols)."""
    size = (panel[0] * n_cols, panel[1] * n_rows + extra_height)
    return plt.subplots(n_rows, n_cols, figsize=size, squeeze=False, **kw)


def colour_map(n: int):
    """A qualitative colour map for n lines (tab10, or tab20 beyond ten)."""
    return plt.get_cmap("tab10" if n <= 10 else "tab20")


def runs_label(n: int) -> str:
    return f"{n} run" + "s" * (n != 1)


def legend_below(ax, shaded: str | None = None) -> None:
    """The panel's legend under its axes, where it cannot cover a curve; `shaded` names the band."""
    handles, labels = ax.get_legend_handles_labels()
    if shaded:
        handles.append(matplotlib.patches.Patch(color="0.5", alpha=0.25, lw=0))
        labels.append(f"shaded: {shaded}")
    labels = [textwrap.fill(label, LEGEND_WRAP, break_long_words=False, break_on_hyphens=False) for label in labels]
    if handles:
        ax.legend(handles, labels, fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.3), ncol=1, frameon=False)


def empty(ax, text: str) -> None:
    """A panel with nothing to draw: its note in the middle, no ticks."""
    ax.text(0.5, 0.5, text, ha="center", va="center", transform=ax.transAxes, color="0.4")
    ax.set_xticks([]), ax.set_yticks([])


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
