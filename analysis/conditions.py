"""How a condition is drawn and named, from what its logs say about it (not from its name).

As in the paper's figures: the colour is the model's kernel size (7: the return model, orange;
1: the reward model, blue; none: the true return, green), the line is solid for a policy with
memory (history > 1) and dashed for the memoryless one (history 1).
"""

from __future__ import annotations

from dataclasses import dataclass

import pandas as pd

KERNEL_COLOURS = {7: "tab:orange", 1: "tab:blue", None: "tab:green"}
OTHER_COLOURS = ("tab:purple", "tab:brown", "tab:pink", "tab:olive", "tab:cyan", "tab:gray")
# Paper order of the lines and bars; unknown conditions follow, sorted.
ORDER = ("return_model", "reward_model", "true_return", "no_memory")


@dataclass(frozen=True)
class Style:
    label: str  # for legends: condition, kernel size, memory
    short: str  # for ticks: condition and kernel size on two lines
    colour: str
    linestyle: str


def style(condition: str, kernel_size: int | None, history: int, index: int = 0) -> Style:
    """The look of one condition. index picks a fallback colour for kernel sizes outside the paper's."""
    k = None if kernel_size is None or pd.isna(kernel_size) else int(kernel_size)
    colour = KERNEL_COLOURS.get(k, OTHER_COLOURS[index % len(OTHER_COLOURS)])
    memory = "no memory" if history == 1 else f"memory {history}"
    kernel = f"K={k if k is not None else 'N/A'}"
    return Style(f"{condition} ({kernel}, {memory})", f"{condition}\n{kernel}", colour, "--" if history == 1 else "-")


def ordered(conditions) -> list[str]:
    """Conditions in the paper's order, unknown ones after it."""
    conditions = list(dict.fromkeys(conditions))
    known = [c for c in ORDER if c in conditions]
    return known + sorted(c for c in conditions if c not in ORDER)


def styles(identity: pd.DataFrame) -> dict[tuple[str, str], Style]:
    """(task, condition) -> Style, from a frame with task, condition, kernel_size, history columns.
    A condition whose runs disagree on kernel size or history takes its first run's."""
    out = {}
    first = identity.drop_duplicates(["task", "condition"])
    for i, row in enumerate(first.itertuples(index=False)):
        out[(row.task, row.condition)] = style(row.condition, row.kernel_size, row.history, i)
    return out
