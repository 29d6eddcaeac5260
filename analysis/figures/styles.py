"""How a group of runs is drawn and named, from what its logs say about it (not from its name).

As in the paper's figures: the colour is the model's kernel size (7: the return model, orange;
1: the reward model, blue; none: the true return, green), the line is solid for a policy with
memory (history > 1) and dashed for the memoryless one (history 1). A group is a condition with
its settings (`analysis.tables.groups`); where a condition of a task has several groups, the first keeps
the kernel size's colour and the others take the next of OTHER_COLOURS, so no two lines of a panel
look alike.
"""

from __future__ import annotations

from dataclasses import dataclass

import pandas as pd

from analysis.metrics.order import ordered_groups

KERNEL_COLOURS = {7: "tab:orange", 1: "tab:blue", None: "tab:green"}
OTHER_COLOURS = ("tab:purple", "tab:brown", "tab:pink", "tab:olive", "tab:cyan", "tab:gray")


@dataclass(frozen=True)
class Style:
    label: str  # for legends: condition, kernel size, memory
    short: str  # for ticks: condition and kernel size on two lines
    colour: str
    linestyle: str


def style(
    condition: str,
    kernel_size: int | None,
    history: int,
    index: int = 0,
    group: str | None = None,
    own_colour: bool = True,
) -> Style:
    """The look of one group (`group`: its label; None: the condition alone). index picks the
    fallback colour for kernel sizes outside the paper's, and for a condition's second and later
    groups (own_colour False)."""
    k = None if kernel_size is None or pd.isna(kernel_size) else int(kernel_size)
    fallback = OTHER_COLOURS[index % len(OTHER_COLOURS)]
    colour = KERNEL_COLOURS.get(k, fallback) if own_colour else fallback
    if history == 1:  # memoryless in its own colour, never the true return's
        colour = "0.25"
    memory = "no memory" if history == 1 else f"memory {history}"
    kernel = f"K={k if k is not None else 'N/A'}"
    name = group or condition
    return Style(f"{name} ({kernel}, {memory})", f"{name}\n{kernel}", colour, "--" if history == 1 else "-")


def styles(identity: pd.DataFrame) -> dict[tuple[str, str], Style]:
    """(task, group) -> Style, from a frame with task, condition, group, kernel_size, history columns.
    A group whose runs disagree on kernel size or history takes its first run's."""
    out = {}
    first = identity.drop_duplicates(["task", "group"])
    fallback = 0
    for task, rows in first.groupby("task", sort=False):
        seen: set[str] = set()
        for group in ordered_groups(rows):
            row = rows[rows["group"] == group].iloc[0]
            own = row.condition not in seen
            seen.add(row.condition)
            k = None if pd.isna(row.kernel_size) else int(row.kernel_size)
            if not own or k not in KERNEL_COLOURS:
                fallback += 1
            out[(task, group)] = style(row.condition, row.kernel_size, row.history, fallback - 1, group, own)
    return out
