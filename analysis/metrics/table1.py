"""Table 1 (hyperparameters and parameter counts), from each log's metadata and its `config` JSON."""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Callable

import pandas as pd

from analysis.tables.load import Run

VARIANTS = ("return_model", "reward_model")  # the two TCN sizes of each task, Table 1's "x (y)"


# (section, row, getter(config, metadata) -> value or None); these rows are the same for both variants.
_SHARED: list[tuple[str, str, Callable[[dict, dict], object]]] = [
    ("Policy", "History length", lambda c, m: c["task"]["history"]),
    ("Policy", "Neurons in 1st layer", lambda c, m: _at(c["task"]["hidden"], 0)),
    ("Policy", "Neurons in 2nd layer", lambda c, m: _at(c["task"]["hidden"], 1)),
    ("Policy", "Parameters (with memory)", lambda c, m: m["policy_params"] if int(m["history"]) > 1 else None),
    (
        "Policy",
        "Parameters (history 1, no_memory)",
        lambda c, m: m["policy_params"] if int(m["history"]) == 1 else None,
    ),
    ("Genetic algorithm", "Mutation standard deviation", lambda c, m: c["task"]["sigma"]),
    ("Genetic algorithm", "Population size", lambda c, m: c["task"]["population"]),
    ("Genetic algorithm", "Number of children", lambda c, m: c["task"]["children"]),
]


_TRAINING: list[tuple[str, str, Callable[[dict, dict], object]]] = [
    ("Training (not in Table 1)", "Learning rate (Adam)", lambda c, m: c["train"]["lr"]),
    ("Training (not in Table 1)", "Minibatch size", lambda c, m: c["train"]["batch_size"]),
    (
        "Training (not in Table 1)",
        "Gradient steps per preference",
        lambda c, m: c["train"].get("steps_per_preference", 0),
    ),
    (
        "Training (not in Table 1)",
        "Gradient steps per generation (fixed part)",
        lambda c, m: c["train"]["steps_per_generation"],
    ),
    ("Training (not in Table 1)", "Schedule patience", lambda c, m: c["schedule"]["patience"]),
    ("Training (not in Table 1)", "Queries per generation at most", lambda c, m: c["schedule"]["max_per_generation"]),
    ("Training (not in Table 1)", "Eval policies (mean-of-best-n)", lambda c, m: c["eval"]["n_best"]),
    ("Training (not in Table 1)", "Budget (training episodes)", lambda c, m: c["budget"]["episodes"]),
]


# Rows of one model variant: getter(config, metadata, variant); metadata values only from runs that trained it.
_MODEL: list[tuple[str, str, Callable[[dict, dict, str], object]]] = [
    ("Return (reward) model", "Neurons per layer", lambda c, m, v: c["task"][v]["channels"]),
    ("Return (reward) model", "Number of layers L", lambda c, m, v: c["task"][v]["levels"]),
    ("Return (reward) model", "Kernel size K", lambda c, m, v: c["task"][v]["kernel_size"]),
    (
        "Return (reward) model",
        "Receptive field (K-1)(2^L-1)+1",
        lambda c, m, v: _trained(c, m, v, "receptive_field_table1"),
    ),
    ("Return (reward) model", "Receptive field of the built TCN", lambda c, m, v: _trained(c, m, v, "receptive_field")),
    ("Return (reward) model", "Parameters", lambda c, m, v: _trained(c, m, v, "model_params")),
]


def _at(values: list, i: int):
    return values[i] if len(values) > i else None


def _trained(config: dict, metadata: dict, variant: str, key: str):
    return (metadata.get(key) or None) if config["condition"]["model"] == variant else None


def _fmt(value) -> str:
    if isinstance(value, float):
        return f"{value:g}"
    return str(value)


def table1(runs: list[Run]) -> pd.DataFrame:
    """Rows (section, hyperparameter); columns (task, variant) for variant in VARIANTS. A cell joins
    the distinct values the task's logs hold with " / " (one value when the runs agree), "" when
    none logged it (e.g. parameter counts of a model no run trained)."""
    cells: dict[tuple[str, str], dict[tuple[str, str], set[str]]] = defaultdict(lambda: defaultdict(set))
    tasks = sorted({r.metadata["task"] for r in runs})
    for run in runs:
        config, metadata, task = run.config, run.metadata, run.metadata["task"]
        for section, name, get in _SHARED + _TRAINING:
            value = get(config, metadata)
            for variant in VARIANTS:
                if value is not None:
                    cells[(section, name)][(task, variant)].add(_fmt(value))
        for section, name, get in _MODEL:
            for variant in VARIANTS:
                value = get(config, metadata, variant) if variant in config["task"] else None
                if value is not None:
                    cells[(section, name)][(task, variant)].add(_fmt(value))
    rows = [(s, n) for s, n, _ in _SHARED + _MODEL + _TRAINING]  # Table 1's order, then the extras
    columns = pd.MultiIndex.from_tuples([(t, v) for t in tasks for v in VARIANTS], names=["task", "model"])
    data = [[" / ".join(sorted(cells[row][col], key=_sort_key)) for col in columns] for row in rows]
    return pd.DataFrame(
        data, index=pd.MultiIndex.from_tuples(rows, names=["section", "hyperparameter"]), columns=columns
    )


def _sort_key(text: str):
    try:
        return (0, float(text), text)
    except ValueError:
        return (1, 0.0, text)
