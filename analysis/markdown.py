"""DataFrames as GitHub markdown tables (pandas' to_markdown needs tabulate, which is not a dependency)."""

from __future__ import annotations

import math

import pandas as pd


def cell(value, digits: int = 4) -> str:
    """One value as table text: floats to `digits` significant digits, NaN/NA as an en dash."""
    if value is None or value is pd.NA or (isinstance(value, float) and math.isnan(value)):
        return "–"
    if isinstance(value, float):
        return f"{value:.{digits}g}"
    return str(value).replace("|", "\\|").replace("\n", " ")


def table(frame: pd.DataFrame, digits: int = 4, index: bool = False) -> str:
    """frame -> markdown table text (header, separator, one line per row)."""
    if index:
        frame = frame.reset_index()
    if frame.empty:
        return "_(none)_"
    head = "| " + " | ".join(map(str, frame.columns)) + " |"
    sep = "|" + "---|" * len(frame.columns)
    rows = ["| " + " | ".join(cell(v, digits) for v in row) + " |" for row in frame.itertuples(index=False)]
    return "\n".join([head, sep, *rows])
