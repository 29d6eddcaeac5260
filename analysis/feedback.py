"""Sweeps over the feedback settings (issue 9): teachers, query methods, schedules, ensembles.

For any set of runs whose configs differ within a task in a feedback key (FEEDBACK_KEYS: teacher,
query, schedule, model.ensemble, train.label_noise; the condition too, but runs that differ only in
it are the paper grid, whose report has this already), each run gets a `variant` label naming the
values that differ, and the report shows:

    final      per task and variant: final mean-of-best-8 (each run: the mean over its last
               FINAL_FRACTION of generations), mean, sd, q25 and q75 over seeds; preferences
               asked; accuracy of the model's fresh predictions against the labels the teacher
               gave and against the oracle's labels; the teacher's own agreement with the oracle;
               the fraction of skips
    curves     mean-of-best-8 against training episodes and against preferences asked (mean, IQR)
    reach      preferences (and episodes) each run had asked when its mean-of-best-8, as a rolling
               mean over REACH_SMOOTH generations, first reached a fixed return level per task

Level (`levels`, or by default per task): the 25th percentile of the runs' final returns, so that
about three quarters of the runs reach it. Runs that never reach it count in `reached`, not in the mean.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pandas as pd

from analysis import figures, markdown, metrics

FEEDBACK_KEYS = ("condition.name", "teacher.", "query.", "schedule.", "model.ensemble", "train.label_noise", "train.ranking_loss")
SHAPE_KEYS = ("query.k", "query.top", "train.ranking_loss", "teacher.grades")  # named together by analysis.shapes.shape_label
FINAL_FRACTION = 0.1  # final return: mean over the last 10 % of a run's generations (at least one)
REACH_SMOOTH = 10  # generations of the rolling mean whose crossing of the level counts
ORACLE = {"gamma": 1.0, "skip_below": None, "beta": math.inf, "eps_mistake": 0.0, "eps_equal": 0.0}


def _flat(d: dict, prefix: str = "") -> dict:
    out = {}
    for k, v in d.items():
        if isinstance(v, dict):
            out.update(_flat(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = json.dumps(v) if isinstance(v, list) else v
    return out


def _teacher(t: dict) -> str:
    knobs = [f"{k}={t.get(k)}" for k, v in ORACLE.items() if t.get(k, v) != v]
    return t["name"] + (f" ({', '.join(knobs)})" if knobs else "")


def _schedule(s: dict) -> str:
    if s["name"] == "fixed_rate":
        return f"fixed_rate 1/{s['episodes_per_preference']:g}"
    if s["name"] == "anneal":
        return f"anneal L={s['total']}, pretrain={s['pretrain']}"
    return s["name"]


def shape_label(config: dict) -> str:
    from analysis.shapes import shape_label as label  # analysis.shapes imports this module

    return label(config)


def variants(runs) -> pd.DataFrame:
    """One row per run: run, task, variant (the feedback settings that differ within its task; "" if none)."""
    rows = [{"run": r.run, "task": r.metadata["task"], "config": r.config} for r in runs]
    out = []
    for task in sorted({r["task"] for r in rows}):
        group = [r for r in rows if r["task"] == task]
        flats = [_flat(r["config"]) for r in group]
        keys = set().union(*flats) if flats else set()
        varying = {k for k in keys if k.startswith(FEEDBACK_KEYS) and len({json.dumps(f.get(k), default=str) for f in flats}) > 1}
        for r in group:
            c, parts = r["config"], []
            if "condition.name" in varying:
                parts.append(c["condition"]["name"])
            if any(k.startswith("teacher.") for k in varying):
                parts.append(_teacher(c.get("teacher", {"name": "oracle"})))
            if any(k.startswith("query.") and k not in SHAPE_KEYS for k in varying):
                q = c.get("query", {"name": "uniform"})
                parts.append(q["name"] + (f" ({q['candidates']} candidates)" if q.get("candidates") else ""))
            if any(k.startswith("schedule.") for k in varying):
                parts.append(_schedule(c.get("schedule", {"name": "early_stopping"})))
            if "model.ensemble" in varying:
                parts.append(f"K={c['model'].get('ensemble', 1)}")
            if "train.label_noise" in varying:
                parts.append(f"label_noise={c['train'].get('label_noise', 0.0)}")
            if varying & set(SHAPE_KEYS):
                parts.append(shape_label(c).rsplit(" ", 1)[0])  # the shape without the schedule (shown above)
            swept = varying - {"condition.name"}  # the condition alone is the paper grid's own report
            out.append({"run": r["run"], "task": task, "variant": " · ".join(parts) if swept else ""})
    return pd.DataFrame(out, columns=["run", "task", "variant"])


def _with_variant(frame: pd.DataFrame, var: pd.DataFrame) -> pd.DataFrame:
    return frame.merge(var[["run", "variant"]], on="run", how="inner")


def final_table(gens: pd.DataFrame, preferences: pd.DataFrame, var: pd.DataFrame) -> pd.DataFrame:
    """Per task and variant: the final return over seeds and the accuracies (module docstring)."""
    g = _with_variant(gens.dropna(subset=["mean_best8"]), var).sort_values("generation")
    n_gen = g.groupby("run")["generation"].transform("size")
    rank = g.groupby("run").cumcount(ascending=False)  # 0 = the last generation
    tail = g[rank < np.maximum(1, np.ceil(FINAL_FRACTION * n_gen))]
    per_run = tail.groupby("run").agg(task=("task", "first"), variant=("variant", "first"), seed=("seed", "first"), final=("mean_best8", "mean"))
    last = g.groupby("run").tail(1).set_index("run")
    per_run["preferences"] = last["preferences"]
    per_run["episodes"] = last["episodes"]
    prefs = _with_variant(metrics.outcomes(preferences), var)
    if len(prefs):
        from pbrl.models.bradley_terry import LABELS, correct

        answered = prefs["label"] != "skip"
        oracle_target = prefs["oracle_label"].map(LABELS).astype(np.float64).to_numpy()
        prefs["correct_oracle"] = correct(prefs["prob_first"].to_numpy(np.float64), oracle_target)
        prefs["teacher_right"] = np.where(answered, (prefs["label"] == prefs["oracle_label"]).astype(np.float64), np.nan)
        prefs["skipped"] = (~answered).astype(np.float64)
        by = prefs.groupby("run")
        per_run["accuracy_given"] = by["correct"].mean()
        per_run["accuracy_oracle"] = by["correct_oracle"].mean()
        per_run["teacher_agreement"] = by["teacher_right"].mean()
        per_run["skip_rate"] = by["skipped"].mean()
    rows = []
    for (task, variant), r in per_run.groupby(["task", "variant"], sort=True):
        f = r["final"]
        row = {"task": task, "variant": variant, "runs": len(r), "seeds": ",".join(map(str, sorted(r["seed"]))),
               "final_mean": f.mean(), "final_sd": f.std(ddof=1) if len(f) > 1 else np.nan,
               "final_q25": f.quantile(0.25), "final_q75": f.quantile(0.75), "preferences": r["preferences"].mean(),
               "episodes_per_preference": (r["episodes"] / r["preferences"].where(r["preferences"] > 0)).mean()}  # fmt: skip
        for col in ("accuracy_given", "accuracy_oracle", "teacher_agreement", "skip_rate"):
            row[col] = r[col].mean() if col in r else np.nan
        rows.append(row)
    cols = ["task", "variant", "runs", "seeds", "final_mean", "final_sd", "final_q25", "final_q75", "preferences",
            "episodes_per_preference", "accuracy_given", "accuracy_oracle", "teacher_agreement", "skip_rate"]  # fmt: skip
    return pd.DataFrame(rows, columns=cols), per_run.reset_index()


def reach_table(gens: pd.DataFrame, var: pd.DataFrame, per_run: pd.DataFrame, levels: dict[str, float] | None = None) -> pd.DataFrame:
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
            rows.append({"task": task, "variant": variant, "level": level, "runs": n, "reached": len(prefs),
                         "preferences_mean": np.mean(prefs) if prefs else np.nan, "preferences_sd": np.std(prefs, ddof=1) if len(prefs) > 1 else np.nan,
                         "episodes_mean": np.mean(eps) if eps else np.nan})  # fmt: skip
    return pd.DataFrame(rows, columns=["task", "variant", "level", "runs", "reached", "preferences_mean", "preferences_sd", "episodes_mean"])


def compute(ds, levels: dict[str, float] | None = None, gens: pd.DataFrame | None = None) -> dict[str, pd.DataFrame] | None:
    """The section's tables, or None when no feedback key differs between the runs of any task."""
    var = variants(ds.runs)
    if var.empty or (var["variant"] == "").all():
        return None
    var = var[var["variant"] != ""]
    gens = metrics.per_generation(ds.episodes, ds.preferences, ds.models) if gens is None else gens
    final, per_run = final_table(gens, ds.preferences, var)
    g = _with_variant(gens, var)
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


def final_figure(final: pd.DataFrame, per_run: pd.DataFrame):
    """Per task: each variant's final return, a dot per seed, the mean (bar) and IQR (error bar)."""
    tasks = sorted(final["task"].unique())
    fig, axes = figures._panels(1, len(tasks))
    for ax, task in zip(axes[0], tasks):
        f = final[final["task"] == task].reset_index(drop=True)
        col = _colours(list(f["variant"]))
        for i, row in f.iterrows():
            ax.errorbar([i], [row["final_mean"]], yerr=[[row["final_mean"] - row["final_q25"]], [row["final_q75"] - row["final_mean"]]],
                        fmt="s", color=col[row["variant"]], capsize=4, ms=6)  # fmt: skip
            seeds = per_run[(per_run["task"] == task) & (per_run["variant"] == row["variant"])]["final"]
            ax.plot(np.full(len(seeds), i) + 0.15, seeds, ".", color=col[row["variant"]], alpha=0.6)
        ax.set_xticks(range(len(f)), f["variant"], rotation=35, ha="right", fontsize=7)
        ax.set_title(figures.task_title(task))
        ax.set_ylabel("final mean-of-best-8 return")
        ax.grid(alpha=0.3)
    fig.suptitle("Final return per setting: mean (square), interquartile range (bar), seeds (dots)", fontsize=10)
    fig.tight_layout()
    return fig


def curves_figure(curves: pd.DataFrame, x: str, xlabel: str):
    tasks = sorted(curves["task"].unique())
    fig, axes = figures._panels(1, len(tasks))
    for ax, task in zip(axes[0], tasks):
        sub = curves[curves["task"] == task]
        col = _colours(sorted(sub["variant"].unique()))
        for variant, c in sub.groupby("variant", sort=True):
            ax.plot(c[x], c["mean"], color=col[variant], lw=1.2, label=f"{variant} ({int(c['runs'].max())} runs)")
            ax.fill_between(c[x], c["q25"], c["q75"], color=col[variant], alpha=0.15, lw=0)
        ax.set_title(figures.task_title(task))
        ax.set_xlabel(xlabel)
        ax.set_ylabel("mean-of-best-8 return")
        ax.grid(alpha=0.3)
        figures._legend_below(ax, shaded="interquartile range between runs")
    fig.suptitle(f"Return against {xlabel} (mean over runs)", fontsize=10)
    fig.tight_layout()
    return fig


def section(ds, out: Path, formats: tuple[str, ...] = ("png", "pdf"), dpi: int = 150, levels: dict[str, float] | None = None,
            gens: pd.DataFrame | None = None) -> list[str]:  # fmt: skip
    """Writes feedback_*.csv and figures into `out`; returns the report's section (markdown lines), [] without a sweep."""
    tables = compute(ds, levels, gens)
    if tables is None:
        return []
    out = Path(out)
    for name, frame in tables.items():
        frame.to_csv(out / f"feedback_{name}.csv", index=False)
    figures.save(final_figure(tables["final"], tables["per_run"]), out, "feedback_final", formats, dpi)
    figures.save(curves_figure(tables["curve_preferences"], "preferences", "preferences asked"), out, "feedback_curves_preferences", formats, dpi)
    figures.save(curves_figure(tables["curve_episodes"], "episodes", "training episodes"), out, "feedback_curves_episodes", formats, dpi)
    image = "png" if "png" in formats else formats[0]
    final = tables["final"].copy()
    for c in final.columns:
        if final[c].dtype.kind == "f":
            final[c] = final[c].round(3)
    reach = tables["reach"].round(3)
    return [
        "## Feedback settings (teacher, query, schedule)",
        "",
        f"Runs told apart by the feedback settings that differ within a task ({markdown.code(', '.join(FEEDBACK_KEYS))}). "
        f"Final: each run's mean-of-best-8 averaged over its last {FINAL_FRACTION:.0%} of generations; mean, sd, q25 and q75 over seeds. "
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
        "Curves: mean over runs, interquartile range shaded; data `feedback_curve_preferences.csv`, `feedback_curve_episodes.csv`.",
        "",
    ]
