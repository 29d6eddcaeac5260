"""Every table the report shows, computed from a loaded Dataset (`compute`)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import pandas as pd

from analysis.metrics import claims as paper_claims
from analysis.metrics import final as finals
from analysis.metrics import heldout as diagnostics
from analysis.metrics import inventory, robust, shapes, table1
from analysis.metrics import paper as metrics
from analysis.metrics.order import ordered_groups
from analysis.tables.dataset import Dataset

AUTO_SMOOTH_ABOVE = 300  # runs longer than this many generations are drawn smoothed by default


@dataclass
class Results:
    """Everything the report shows, as DataFrames (see the module docstring for the files)."""

    generations: pd.DataFrame
    summary: pd.DataFrame
    achieved: pd.DataFrame
    figure2: pd.DataFrame
    figure3: pd.DataFrame
    figure4: pd.DataFrame
    preference_rate: pd.DataFrame
    preference_rate_curves: pd.DataFrame
    table1: pd.DataFrame
    runs: pd.DataFrame
    seeds: pd.DataFrame
    bad: pd.DataFrame
    claims: pd.DataFrame | None  # None when the folder lacks runs the claims need (claims_missing says which)
    claims_missing: list[str]
    diagnostics: dict = None  # analysis.metrics.heldout.compute: held-out predictions, accuracy and loss curves
    smooth: int = 1
    final_generations: int = finals.GENERATIONS


def auto_smooth(gens: pd.DataFrame) -> int:
    """The default smoothing: for runs of more than AUTO_SMOOTH_ABOVE generations, a rolling mean over
    1 % of the longest run's generations (32 for 3,125); 1 (raw) otherwise."""
    longest = int(gens.groupby("run")["generation"].nunique().max()) if len(gens) else 0
    return math.ceil(longest / 100) if longest > AUTO_SMOOTH_ABOVE else 1


def achieved(summary: pd.DataFrame, runs: pd.DataFrame, final_generations: int = finals.GENERATIONS) -> pd.DataFrame:
    """Per task and group: what its runs achieved (final over seeds, preferences, accuracy, wall time)."""
    rows = []
    final_column = finals.column(final_generations)
    s = (
        summary.merge(runs[["run", "status", "wall_s"]], on="run", how="left")
        if len(runs)
        else summary.assign(status=[], wall_s=[])
    )
    for task, t in s.groupby("task", sort=True):
        for group in ordered_groups(t):
            g = t[t["group"] == group]
            f = finals.over_seeds(g.groupby("seed")[final_column].mean())
            statuses = g["status"].value_counts()
            rows.append(
                {
                    "task": task,
                    "group": group,
                    "runs": len(g),
                    "seeds": ", ".join(map(str, sorted(set(g["seed"])))),
                    "status": ", ".join(f"{n} {k}" for k, n in statuses.items()),
                    "final_mean": f["final_mean"],
                    "final_sd": f["final_sd"],
                    "generations": int(g["generations"].max()),
                    "preferences": g["preferences"].mean(),
                    "accuracy": g["accuracy"].mean(),
                    "wall_s": g["wall_s"].mean(),
                }
            )
    cols = [
        "task",
        "group",
        "runs",
        "seeds",
        "status",
        "final_mean",
        "final_sd",
        "generations",
        "preferences",
        "accuracy",
        "wall_s",
    ]
    return pd.DataFrame(rows, columns=cols)


def compute(
    ds: Dataset,
    bins: int = 20,
    window: int = 50,
    points: int = 2000,
    smooth: int | None = 1,
    final_generations: int = finals.GENERATIONS,
) -> Results:
    """All metric tables of a loaded Dataset (curves smoothed by a per-run rolling mean over `smooth`
    generations; None: `auto_smooth`)."""
    gens = shapes.with_effort(
        metrics.per_generation(ds.episodes, ds.preferences, ds.models), ds.tables["rankings"], ds.preferences
    )
    smooth = auto_smooth(gens) if smooth is None else smooth
    summary = finals.with_column(  # the one final, named by its definition (final_mean_best8_last100)
        metrics.run_summary(gens, ds.preferences, ds.models, final_generations), gens, final_generations
    )
    rate = metrics.preference_rate(gens, window)
    calibration = metrics.calibration(ds.preferences, bins)
    runs = inventory.runs_table(ds.runs, summary, ds.root)
    missing = paper_claims.missing(ds.identity)
    claims = (
        None
        if missing
        else paper_claims.claims(
            ds.episodes, summary, gens, calibration, paper_claims.table1_rows(ds.runs), final_generations
        )
    )
    return Results(
        generations=gens,
        summary=summary,
        achieved=achieved(summary, runs, final_generations),
        figure2=metrics.curves(
            diagnostics.smooth(gens, ["mean_best8"], smooth), "mean_best8", points=points, median=True
        ),
        figure3=calibration,
        figure4=robust.model_metrics(ds.preferences, ds.models),
        preference_rate=rate,
        preference_rate_curves=metrics.curves(
            diagnostics.smooth(rate, ["rate_window"], smooth), "rate_window", points=points
        ),
        table1=table1.table1(ds.runs),
        runs=runs,
        seeds=inventory.seeds_table(ds.runs),
        bad=inventory.bad_table(ds.bad, ds.truncated, ds.root),
        claims=claims,
        claims_missing=missing,
        diagnostics=diagnostics.compute(ds.episodes, gens, smooth, points),
        smooth=smooth,
        final_generations=final_generations,
    )
