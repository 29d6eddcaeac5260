"""The order of conditions and groups in every table and figure: the paper's, unknown ones after it."""

from __future__ import annotations

import pandas as pd

# Paper order of the lines and bars; unknown conditions follow, sorted.
ORDER = ("return_model", "reward_model", "true_return", "no_memory")


def ordered(conditions) -> list[str]:
    """Conditions in the paper's order, unknown ones after it."""
    conditions = list(dict.fromkeys(conditions))
    known = [c for c in ORDER if c in conditions]
    return known + sorted(c for c in conditions if c not in ORDER)


def ordered_groups(frame: pd.DataFrame) -> list[str]:
    """The groups of a frame with condition and group columns: by condition in the paper's order,
    then by label."""
    pairs = frame[["condition", "group"]].drop_duplicates()
    rank = {c: i for i, c in enumerate(ordered(pairs["condition"]))}
    return [g for _, g in sorted(zip(pairs["condition"].map(rank), pairs["group"]))]
