"""The one "final" value of a run, used by every table, figure, CSV and claim that shows one.

final = the mean of a run's mean-of-best-8 over its last N generations (N = `GENERATIONS`, 100,
set by each command's `--final-generations`; a run with fewer generations: all of them). One
generation's value moves with the GA's noise, and 100 generations are 3 % of a 100k-episode run.
Over seeds, a group's final is the mean (and sd, quartiles) of its runs' finals.
"""

from __future__ import annotations

import argparse

import numpy as np
import pandas as pd

GENERATIONS = 100
FLAG = "--final-generations"
LEGACY = "final_mean_best8"  # the column's old name, which read as one generation's value


def column(n: int = GENERATIONS) -> str:
    """The per-run column that holds the final, named by its definition: `final_mean_best8_last100`."""
    return f"final_mean_best8_last{n}"


def describe(n: int = GENERATIONS) -> str:
    """The definition in force, for captions."""
    if n == 1:
        return "final = a run's mean-of-best-8 in its last generation"
    return f"final = the mean of a run's mean-of-best-8 over its last {n} generations (all of them in a shorter run)"


def add_argument(parser: argparse.ArgumentParser, positive) -> None:
    """The one flag that changes the definition, the same in every command."""
    parser.add_argument(
        FLAG,
        type=positive,
        default=GENERATIONS,
        metavar="N",
        dest="final_generations",
        help="a run's final value: the mean of its mean-of-best-8 over its last N generations (1: the last one)",
    )


def per_run(generations: pd.DataFrame, n: int = GENERATIONS, value: str = "mean_best8") -> pd.DataFrame:
    """One row per run: its identity columns found in `generations`, `final` (the mean of `value`
    over its last n generations that have one) and `final_generations` (how many were averaged)."""
    ident = [c for c in ("task", "condition", "group", "seed") if c in generations]
    g = generations.dropna(subset=[value]).sort_values("generation", kind="stable")
    tail = g.groupby("run", sort=False, observed=True).tail(n)
    agg = {c: (c, "first") for c in ident} | {"final": (value, "mean"), "final_generations": (value, "size")}
    out = tail.groupby("run", observed=True).agg(**agg)
    return out.reset_index()


def with_column(summary: pd.DataFrame, generations: pd.DataFrame, n: int = GENERATIONS) -> pd.DataFrame:
    """`summary` (one row per run, a `run` column) with its final in `column(n)`, computed here by `per_run`
    (whatever `summary` carried before under LEGACY or `column(n)` is dropped), placed where LEGACY was."""
    f = per_run(generations, n).set_index("run")["final"]
    cols = list(summary.columns)
    at = cols.index(LEGACY) if LEGACY in cols else len(cols)
    out = summary.drop(columns=[c for c in (LEGACY, column(n)) if c in cols])
    out.insert(min(at, len(out.columns)), column(n), out["run"].map(f).astype("float64"))
    return out


def over_seeds(finals: pd.Series) -> dict[str, float]:
    """mean, sd (NaN for one run), q25, q75 and n of a group's runs' finals."""
    f = finals.dropna()
    return {
        "final_mean": f.mean() if len(f) else np.nan,
        "final_sd": f.std(ddof=1) if len(f) > 1 else np.nan,
        "final_q25": f.quantile(0.25) if len(f) else np.nan,
        "final_q75": f.quantile(0.75) if len(f) else np.nan,
    }
