"""Tables read from the logs: Table 1 (hyperparameters and parameter counts, from each log's
metadata and its `config` JSON), the runs, and the seeds that are missing.

Paths in these tables are relative to the folder analysed (`relative`), so a committed CSV names no
machine's folders.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Callable
from pathlib import Path

import pandas as pd

from analysis import markdown
from analysis.conditions import ordered, ordered_groups
from analysis.load import BadLog, Run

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


def relative(path: Path, root: Path) -> str:
    """`path` relative to the analysed folder (its name for the folder itself, or a file analysed alone)."""
    path, root = Path(path), Path(root)
    base = root if root.is_dir() else root.parent
    try:
        return path.resolve().relative_to(base.resolve()).as_posix()
    except ValueError:
        return path.name


def runs_table(runs: list[Run], summary: pd.DataFrame, root: Path | None = None) -> pd.DataFrame:
    """One row per loaded run: identity, status, records, wall_s, the `metrics.run_summary` columns,
    path (relative to `root` when given)."""
    base = pd.DataFrame(
        [
            {
                **r.identity,
                "status": r.status,
                "records": r.records,
                "wall_s": r.wall_s,
                "note": r.error if not r.complete else "; ".join(f"{k}={v}" for k, v in r.end.items() if k != "status"),
                "path": relative(r.path, root) if root is not None else str(r.path),
            }
            for r in runs
        ]
    )
    if base.empty:
        return base
    cols = [c for c in summary.columns if c not in base.columns or c == "run"]
    out = base.merge(summary[cols], on="run", how="left")
    front = ["run", "task", "condition", "group", "seed", "kernel_size", "history", "status", "records"]
    out = out[front + [c for c in out.columns if c not in front + ["note", "path"]] + ["note", "path"]]
    return out.sort_values(["task", "condition", "group", "seed", "run"], key=_condition_key, ignore_index=True)


def _condition_key(col: pd.Series) -> pd.Series:
    if col.name == "condition":
        order = {c: i for i, c in enumerate(ordered(col))}
        return col.map(order)
    return col


def seeds_table(runs: list[Run]) -> pd.DataFrame:
    """Per task and group: the seeds found, the seeds missing compared with the task's other groups,
    and seeds found twice. Only groups that have runs: a folder is not assumed to be any grid."""
    ident = pd.DataFrame([r.identity for r in runs], columns=["task", "condition", "group", "seed"])
    rows = []
    for task, t in ident.groupby("task", sort=True):
        all_seeds = sorted(set(t["seed"]))
        for group in ordered_groups(t):
            g = t[t["group"] == group]
            seeds = sorted(g["seed"])
            dupes = sorted({s for s in seeds if seeds.count(s) > 1})
            rows.append(
                {
                    "task": task,
                    "condition": g["condition"].iloc[0],
                    "group": group,
                    "runs": len(seeds),
                    "seeds": ", ".join(map(str, sorted(set(seeds)))),
                    "missing_seeds": ", ".join(str(s) for s in all_seeds if s not in seeds),
                    "duplicate_seeds": ", ".join(map(str, dupes)),
                }
            )
    return pd.DataFrame(
        rows, columns=["task", "condition", "group", "runs", "seeds", "missing_seeds", "duplicate_seeds"]
    )


def bad_table(bad: list[BadLog], truncated: list[Run], root: Path | None = None) -> pd.DataFrame:
    """The logs left out (bad: unreadable or altered) and those read only in part (truncated or damaged), each with the reason."""
    where = (lambda p: relative(p, root)) if root is not None else str
    rows = [
        {"path": where(b.path), "problem": "left out", "reason": b.reason.replace(str(b.path), where(b.path))}
        for b in bad
    ]
    rows += [
        {
            "path": where(r.path),
            "problem": f"{'damaged' if r.damaged else 'truncated'}, {r.records} records recovered",
            "reason": r.error,
        }
        for r in truncated
    ]
    return pd.DataFrame(rows, columns=["path", "problem", "reason"])
