"""Sweeps over settings (issue 9 and after): teachers, query methods, schedules, ensembles, any key.

For every task where a condition holds several groups (`analysis.groups`: runs whose configs differ
in a key other than the seed), the report shows the task's groups side by side:

    final      per task and group: the final mean-of-best-8 (`analysis.final`), mean, sd, q25 and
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

from pathlib import Path

import numpy as np
import pandas as pd

from analysis import diagnostics, figures, markdown, metrics
from analysis import final as finals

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
        from pbrl.models.bradley_terry import LABELS, correct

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


def _colours(variants_: list[str]) -> dict[str, tuple]:
    cmap = figures.plt.get_cmap("tab10" if len(variants_) <= 10 else "tab20")
    return {v: cmap(i % cmap.N) for i, v in enumerate(variants_)}


def final_figure(final: pd.DataFrame, per_run: pd.DataFrame, definition: str = finals.describe()):
    """Per task: each variant's final return, a dot per seed, the mean (square) and IQR over seeds (bar)."""
    tasks = sorted(final["task"].unique())
    fig, axes = figures._panels(1, len(tasks))
    for ax, task in zip(axes[0], tasks):
        f = final[final["task"] == task].reset_index(drop=True)
        col = _colours(list(f["variant"]))
        for i, row in f.iterrows():
            ax.errorbar(
                [i],
                [row["final_mean"]],
                yerr=[[row["final_mean"] - row["final_q25"]], [row["final_q75"] - row["final_mean"]]],
                fmt="s",
                color=col[row["variant"]],
                capsize=4,
                ms=6,
            )
            seeds = per_run[(per_run["task"] == task) & (per_run["variant"] == row["variant"])]["final"]
            ax.plot(np.full(len(seeds), i) + 0.15, seeds, ".", color=col[row["variant"]], alpha=0.6)
        ax.set_xticks(range(len(f)), f["variant"], rotation=35, ha="right", fontsize=7)
        ax.set_xlim(-0.6, len(f) - 0.4)  # the first square and the last seed dots stay inside the frame
        ax.margins(y=0.1)  # the highest and lowest dots too
        ax.set_title(figures.task_title(task))
        ax.set_ylabel("final mean-of-best-8 return")
        ax.grid(alpha=0.3)
    fig.suptitle(
        f"Final return per setting: mean over seeds (square), interquartile range (bar), seeds (dots)\n{definition}",
        fontsize=10,
    )
    fig.tight_layout()
    return fig


def curves_figure(curves: pd.DataFrame, x: str, xlabel: str):
    tasks = sorted(curves["task"].unique())
    fig, axes = figures._panels(1, len(tasks))
    for ax, task in zip(axes[0], tasks):
        sub = curves[curves["task"] == task]
        col = _colours(sorted(sub["variant"].unique()))
        for variant, c in sub.groupby("variant", sort=True):
            ax.plot(
                c[x], c["mean"], color=col[variant], lw=1.2, label=f"{variant} ({figures._runs(int(c['runs'].max()))})"
            )
            ax.fill_between(c[x], c["q25"], c["q75"], color=col[variant], alpha=0.15, lw=0)
        ax.set_title(figures.task_title(task))
        ax.set_xlabel(xlabel)
        ax.set_ylabel("mean-of-best-8 return")
        ax.grid(alpha=0.3)
        figures._legend_below(ax, shaded="interquartile range between seeds")
    fig.suptitle(f"Return against {xlabel} (mean over seeds)", fontsize=10)
    fig.tight_layout()
    return fig


def section(
    ds,
    out: Path,
    formats: tuple[str, ...] = ("png", "pdf"),
    dpi: int = 150,
    levels: dict[str, float] | None = None,
    gens: pd.DataFrame | None = None,
    final_generations: int = finals.GENERATIONS,
    smooth_n: int = 1,
) -> list[str]:
    """Writes feedback_*.csv and figures into `out`; returns the report's section (markdown lines), [] without a sweep."""
    tables = compute(ds, levels, gens, final_generations, smooth_n)
    if tables is None:
        return []
    out = Path(out)
    for name, frame in tables.items():
        frame.to_csv(out / f"feedback_{name}.csv", index=False)
    definition = finals.describe(final_generations)
    figures.save(final_figure(tables["final"], tables["per_run"], definition), out, "feedback_final", formats, dpi)
    figures.save(
        curves_figure(tables["curve_preferences"], "preferences", "preferences asked"),
        out,
        "feedback_curves_preferences",
        formats,
        dpi,
    )
    figures.save(
        curves_figure(tables["curve_episodes"], "episodes", "training episodes"),
        out,
        "feedback_curves_episodes",
        formats,
        dpi,
    )
    image = "png" if "png" in formats else formats[0]
    final = tables["final"].copy()
    for c in final.columns:
        if final[c].dtype.kind == "f":
            final[c] = final[c].round(3)
    reach = tables["reach"].round(3)
    return [
        "## Settings compared (teacher, query, schedule, any key)",
        "",
        "The groups of each task where a condition was run with several settings: runs are told apart by every config key "
        "that differs between them except the seed (the label names the keys that differ within a condition). "
        f"{definition[0].upper() + definition[1:]}; mean, sd, q25 and q75 over seeds. "
        "accuracy_given / accuracy_oracle: the model's fresh predictions (P(first) when asked) against the teacher's labels "
        "and against the oracle's (ties left out, p = 0.5 counts half); teacher_agreement: the teacher's answers equal to "
        "the oracle's (skips left out); skip_rate: pairs the teacher did not answer. Data: `feedback_final.csv`, per run `feedback_per_run.csv`.",
        "",
        f"![Final return per setting](feedback_final.{image})",
        "",
        markdown.table(final),
        "",
        f"Preferences needed: the preferences asked when a run's mean-of-best-8, as a rolling mean over {REACH_SMOOTH} generations, "
        "first reached the task's `level` (default: the 25th percentile of all its runs' final returns); mean and sd over the "
        "runs that reached it (`reached` of `runs`). Data: `feedback_reach.csv`.",
        "",
        markdown.table(reach),
        "",
        f"![Return against preferences asked](feedback_curves_preferences.{image})",
        "",
        f"![Return against training episodes](feedback_curves_episodes.{image})",
        "",
        "Curves: mean over seeds, interquartile range shaded; data `feedback_curve_preferences.csv`, `feedback_curve_episodes.csv`."
        + diagnostics.smoothing_note(smooth_n),
        "",
    ]
