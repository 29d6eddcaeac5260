"""DataFrames as GitHub markdown tables (pandas' to_markdown needs tabulate, which is not a dependency)."""

from __future__ import annotations

import math

import pandas as pd

_MARKDOWN = str.maketrans(
    {c: "\\" + c for c in "\\`*[]!|$~"} | {"<": "&lt;", ">": "&gt;", "&": "&amp;", "\n": " ", "\r": " "}
)


def escape(text) -> str:
    """Text from a log as literal markdown: no HTML, links, images, emphasis, math or table breaks."""
    return str(text).translate(_MARKDOWN)


def code(text) -> str:
    """A path or name as inline code; escaped text instead when it holds a backtick (which would end it)."""
    text = str(text).replace("\n", " ").replace("\r", " ")
    return escape(text) if "`" in text else f"`{text}`"


def cell(value, digits: int = 4) -> str:
    """One value as table text: floats to `digits` significant digits, NaN/NA as an en dash."""
    if value is None or value is pd.NA or (isinstance(value, float) and math.isnan(value)):
        return "–"
    if isinstance(value, float):
        return f"{value:.{digits}g}"
    return escape(value)


def table(frame: pd.DataFrame, digits: int = 4, index: bool = False) -> str:
    """frame -> markdown table text (header, separator, one line per row)."""
    if index:
        frame = frame.reset_index()
    if frame.empty:
        return "_(none)_"
    head = "| " + " | ".join(map(escape, frame.columns)) + " |"
    sep = "|" + "---|" * len(frame.columns)
    rows = ["| " + " | ".join(cell(v, digits) for v in row) + " |" for row in frame.itertuples(index=False)]
    return "\n".join([head, sep, *rows])
