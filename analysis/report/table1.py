"""Table 1 as the paper prints it, in markdown (the table of `analysis.metrics.table1`)."""

from __future__ import annotations

from collections.abc import Callable

import pandas as pd

from analysis.metrics.table1 import VARIANTS
from analysis.report import markdown


def table1_markdown(table: pd.DataFrame, titles: Callable[[str], str] = str) -> str:
    """Table 1 as the paper prints it: one column per task; the model rows as "return model (reward
    model)", other rows so only where the two differ. Task titles and cells come from logs: escaped."""
    tasks = list(dict.fromkeys(table.columns.get_level_values("task")))
    table = table.map(markdown.escape)
    lines = ["| | " + " | ".join(markdown.escape(titles(t)) for t in tasks) + " |", "|---|" + "---|" * len(tasks)]
    section = None
    for (sec, name), row in table.iterrows():
        if sec != section:
            lines.append(f"| **{sec}** |" + " |" * len(tasks))
            section = sec
        cells = []
        for t in tasks:
            a, b = row[(t, VARIANTS[0])], row[(t, VARIANTS[1])]
            both = sec == "Return (reward) model" or a != b
            cells.append(f"{a or '–'} ({b or '–'})" if both else a)
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return "\n".join(lines)
