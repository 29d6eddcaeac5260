"""Sweeps over settings (issue 9 and after): teachers, query methods, schedules, ensembles, any key.

For every task where a condition holds several groups (`analysis.tables.groups`: runs whose configs differ
in a key other than the seed), the report shows the task's groups side by side:

    final      per task and group: the final mean-of-best-8 (`analysis.metrics.final`), mean, sd, q25 and
               q75 over seeds; preferences asked; accuracy of the model's fresh predictions against
               the labels the teacher gave and against the oracle's labels; the teacher's own
               agreement with the oracle; the fraction of skips
    curves     mean-of-best-8 against training episodes and against preferences asked (mean, IQR)
    reach      preferences (and episodes) each run had asked when its mean-of-best-8, as a rolling
               mean over REACH_SMOOTH generations, first reached a fixed return level per task

Level (`levels`, or by default per task): the 25th percentile of the runs' final returns, so that
about three quarters of the runs reach it. Runs that never reach it count in `reached`, not in the mean.
A folder whose groups are its conditions (the paper grid) gets no such section: Figure 2 and the
runs table already are that comparison.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from analysis.metrics import final as finals
from analysis.metrics import heldout as diagnostics
from analysis.metrics import paper as metrics
from pbrl.models.rank_math import LABELS, correct

REACH_SMOOTH = 10  # generations of the rolling mean whose crossing of the level counts


def variants(identity: pd.DataFrame) -> pd.DataFrame:
    """run, task, variant (the group label) of the runs of every task where some condition holds
    several groups; empty when there is none. identity: one row per run (task, condition, group)."""
    per = identity.groupby(["task", "condition"], observed=True)["group"].nunique()
    tasks = sorted({task for (task, _), n in per.items() if n > 1})
    out = identity[identity["task"].isin(tasks)][["run", "task", "group"]].rename(columns={"group": "variant"})
    return out.astype({"run": str, "task": str, "variant": str}).reset_index(drop=True)


def _with_variant(frame: pd.DataFrame, var: pd.DataFrame) -> pd.DataFrame:
    return frame.merge(var[["run", "variant"]], on="run", how="inner")


def final_table(
    gens: pd.DataFrame, preferences: pd.DataFrame, var: pd.DataFrame, final_generations: int = finals.GENERATIONS
) -> pd.DataFrame:
    """Per task and variant: the final return over seeds and the accuracies (module docstring)."""
    g = _with_variant(gens.dropna(subset=["mean_best8"]), var).sort_values("generation")
    per_run = finals.per_run(g, final_generations).set_index("run")
    per_run["variant"] = g.groupby("run")["variant"].first()
    per_run = per_run[["task", "variant", "seed", "final"]]
    last = g.groupby("run").tail(1).set_index("run")
    per_run["preferences"] = last["preferences"]
    per_run["episodes"] = last["episodes"]
    prefs = _with_variant(metrics.outcomes(preferences), var)
    if len(prefs):
        answered = prefs["label"] != "skip"
        oracle_target = prefs["oracle_label"].map(LABELS).astype(np.float64).to_numpy()
        prefs["correct_oracle"] = correct(prefs["prob_first"].to_numpy(np.float64), oracle_target)
        prefs["teacher_right"] = np.where(
            answered, (prefs["label"] == prefs["oracle_label"]).astype(np.float64), np.nan
        )
        prefs["skipped"] = (~answered).astype(np.float64)
        by = prefs.groupby("run")
        per_run["accuracy_given"] = by["correct"].mean()
        per_run["accuracy_oracle"] = by["correct_oracle"].mean()
        per_run["teacher_agreement"] = by["teacher_right"].mean()
        per_run["skip_rate"] = by["skipped"].mean()
    rows = []
    for (task, variant), r in per_run.groupby(["task", "variant"], sort=True):
        row = {
            "task": task,
            "variant": variant,
            "runs": len(r),
            "seeds": ",".join(map(str, sorted(r["seed"]))),
            **finals.over_seeds(r.groupby("seed")["final"].mean()),
            "preferences": r["preferences"].mean(),
            "episodes_per_preference": (r["episodes"] / r["preferences"].where(r["preferences"] > 0)).mean(),
        }
        for col in ("accuracy_given", "accuracy_oracle", "teacher_agreement", "skip_rate"):
            row[col] = r[col].mean() if col in r else np.nan
        rows.append(row)
    cols = [
        "task",
        "variant",
        "runs",
        "seeds",
        "final_mean",
        "final_sd",
        "final_q25",
        "final_q75",
        "preferences",
        "episodes_per_preference",
        "accuracy_given",
        "accuracy_oracle",
        "teacher_agreement",
        "skip_rate",
    ]
    return pd.DataFrame(rows, columns=cols), per_run.reset_index()


def reach_table(
    gens: pd.DataFrame, var: pd.DataFrame, per_run: pd.DataFrame, levels: dict[str, float] | None = None
) -> pd.DataFrame:
    """Per task and variant: preferences and episodes asked when the smoothed return first reached the level."""
    g = _with_variant(gens.dropna(subset=["mean_best8"]), var).sort_values(["run", "generation"]).copy()
    g["smoothed"] = g.groupby("run")["mean_best8"].transform(lambda s: s.rolling(REACH_SMOOTH, min_periods=1).mean())
    rows = []
    for task, t in g.groupby("task", sort=True):
        level = (levels or {}).get(task, per_run.loc[per_run["task"] == task, "final"].quantile(0.25))
        for variant, v in t.groupby("variant", sort=True):
            prefs, eps, n = [], [], 0
            for _, r in v.groupby("run"):
                n += 1
                hit = r[r["smoothed"] >= level]
                if len(hit):
                    prefs.append(hit["preferences"].iloc[0]), eps.append(hit["episodes"].iloc[0])
            rows.append(
                {
                    "task": task,
                    "variant": variant,
                    "level": level,
                    "runs": n,
                    "reached": len(prefs),
                    "preferences_mean": np.mean(prefs) if prefs else np.nan,
                    "preferences_sd": np.std(prefs, ddof=1) if len(prefs) > 1 else np.nan,
                    "episodes_mean": np.mean(eps) if eps else np.nan,
                }
            )
    return pd.DataFrame(
        rows,
        columns=["task", "variant", "level", "runs", "reached", "preferences_mean", "preferences_sd", "episodes_mean"],
    )


def compute(
    ds,
    levels: dict[str, float] | None = None,
    gens: pd.DataFrame | None = None,
    final_generations: int = finals.GENERATIONS,
    smooth_n: int = 1,
) -> dict[str, pd.DataFrame] | None:
    """The section's tables, or None when no condition of any task holds several groups. The curves
    are drawn from a per-run rolling mean over `smooth_n` generations."""
    var = variants(ds.identity)
    if var.empty:
        return None
    gens = metrics.per_generation(ds.episodes, ds.preferences, ds.models) if gens is None else gens
    final, per_run = final_table(gens, ds.preferences, var, final_generations)
    g = _with_variant(diagnostics.smooth(gens, ["mean_best8"], smooth_n), var)
    by = ["task", "variant"]
    return {
        "final": final,
        "per_run": per_run,
        "reach": reach_table(gens, var, per_run, levels),
        "curve_episodes": metrics.curves(g, "mean_best8", x="episodes", by=by),
        "curve_preferences": metrics.curves(g, "mean_best8", x="preferences", by=by),
    }
