"""Rankings and graded pairs in the report (issue 24; README "Rankings and graded preferences").

Recomputed from the logs' raw records:

    rankings       one row per /ranking record (runs with query.k > 2; the loader's `rankings` table),
                   with the model's fresh metrics at the moment of asking: its accuracy over the
                   implied pairs (against the given ranking and the oracle's), Kendall's tau-b
                   between its order and the given one, and the Plackett-Luce log-likelihood of the
                   given ranking (pbrl/models/plackett_luce.py, ties as shared stages)
    with_effort    per run and generation, the teacher's effort so far counted three ways: queries
                   (a pair or a ranking is one), preference-equivalents (a ranking of K counts K - 1,
                   a top-m one m; pbrl.models.rank_math.equivalents) and implied pairwise comparisons
                   (K(K-1)/2, fewer for top-m); ranking runs get their queries and fresh accuracy here
    eval_kendall   per run and generation, Kendall's tau-b between predicted and true returns of the
                   held-out eval episodes
    per_run        each run's final return, effort, eval tau, fresh accuracies (plain, and weighted
                   by strength for graded pairs), fresh ranking metrics and calibration error
    summary/reach  per task and shape over seeds; the effort each shape needed to reach a level
    against_pairs  per task, each ranking or graded shape's final against each binary-pairs shape's:
                   the difference of means, its bootstrap 95 % interval, the exact rank-sum p and
                   the verdict's words (`analysis.metrics.verdicts`: "yes" = beats pairs at p < 0.05)

A shape is named from the run's config (`shape_label`), followed by the other settings its group
differs in (`setting_label`: a teacher, a noise level); only runs of the same task that differ in
nothing but the seed form one row.
"""

from __future__ import annotations

import math
import re

import numpy as np
import pandas as pd

from analysis.metrics import final as finals
from analysis.metrics import paper as metrics
from analysis.metrics import verdicts
from analysis.metrics.settings import REACH_SMOOTH
from analysis.tables.groups import SEPARATOR
from pbrl.feedback.grades import weighted_accuracy
from pbrl.models.rank_math import (
    LABELS,
    UNRANKED,
    correct,
    equivalents,
    kendall_tau,
    log_prob_orders,
    nll,
    pair_hits,
    pair_targets,
)

LEVELS = {"copy_memory": -1.0, "pendulum_xy": -600.0}  # fixed levels of `reach` (README): above the memoryless optimum


def shape_label(config: dict) -> str:
    """A run's query shape and rate, e.g. 'pairs 1/14', 'graded pairs (3 grades) 1/14', 'rankings of 4 (Plackett-Luce) 1/42'."""
    q, t, tr, s = (
        config.get("query", {}),
        config.get("teacher", {}),
        config.get("train", {}),
        config.get("schedule", {}),
    )
    k = q.get("k", 2)
    if k > 2:
        loss = "implied pairs" if tr.get("ranking_loss") == "pairwise" else "Plackett-Luce"
        label = f"rankings of {k}" + (f", top {q['top']}" if q.get("top") else "") + f" ({loss})"
    elif t.get("grades"):
        label = f"graded pairs ({len(t['grades'])} grades)"
    else:
        label = "pairs"
    rate = (
        f" 1/{s['episodes_per_preference']:g}"
        if s.get("name") == "fixed_rate"
        else f" {s.get('name', 'early_stopping')}"
    )
    return label + rate


def fresh(rankings: pd.DataFrame) -> pd.DataFrame:
    """`rankings` with the model's fresh metrics per answered ranking (module docstring): k,
    equivalents, implied_pairs, accuracy (pairs against the given ranking), accuracy_oracle,
    kendall (model vs given order), log_likelihood, and the implied pairs' `confidence` and `hit` lists."""
    out = rankings.copy()
    cols = {
        c: []
        for c in (
            "k",
            "equivalents",
            "implied_pairs",
            "accuracy",
            "accuracy_oracle",
            "teacher_agreement",
            "kendall",
            "log_likelihood",
            "confidence",
            "hit",
        )
    }
    for row in out.itertuples():
        k, top = len(row.episodes), int(row.top) or None
        m = k - (top or k)
        (
            cols["k"].append(k),
            cols["equivalents"].append(equivalents(k, top)),
            cols["implied_pairs"].append(math.comb(k, 2) - math.comb(m, 2)),
        )
        predicted = np.asarray(row.predicted, dtype=np.float64)
        oracle = _ranks(row.oracle_order, row.oracle_groups, k)
        cols["accuracy_oracle"].append(_nanmean(pair_hits(predicted, oracle)))
        if row.label == "skip":
            for c in ("accuracy", "teacher_agreement", "kendall", "log_likelihood"):
                cols[c].append(math.nan)
            cols["confidence"].append(()), cols["hit"].append(())
            continue
        ranks = _ranks(row.order, row.groups, k)
        hits = pair_hits(predicted, ranks)
        i, j = np.triu_indices(k, k=1)
        conf = 1.0 / (1.0 + np.exp(-np.abs(predicted[i] - predicted[j])))
        keep = np.isfinite(hits)
        cols["accuracy"].append(_nanmean(hits))
        given, truth = pair_targets(ranks), pair_targets(oracle)
        known = np.isfinite(given)
        cols["teacher_agreement"].append(float((given[known] == truth[known]).mean()) if known.any() else math.nan)
        cols["kendall"].append(kendall_tau(predicted, -ranks.astype(np.float64)))
        cols["log_likelihood"].append(_log_likelihood(predicted, ranks))
        cols["confidence"].append(tuple(conf[keep])), cols["hit"].append(tuple(hits[keep]))
    for c, v in cols.items():
        out[c] = v
    return out


def _ranks(order, groups, k: int) -> np.ndarray:
    out = np.full(k, UNRANKED, dtype=np.int64)
    out[list(order)] = groups
    return out


def _nanmean(x) -> float:
    x = np.asarray(x, dtype=np.float64)
    return float(np.nanmean(x)) if np.isfinite(x).any() else math.nan


def _log_likelihood(predicted: np.ndarray, ranks: np.ndarray) -> float:
    """log P of the given ranking: for a strict full ranking the Plackett-Luce log-probability; with
    ties or top-m, minus the loss of `pbrl.models.rank_math.nll` (ties as shared stages)."""
    if len(set(ranks.tolist())) == len(ranks) and (ranks < UNRANKED).all():
        order = np.argsort(ranks)
        return float(log_prob_orders(predicted, order[None])[0])
    return -float(nll(predicted, ranks))


def with_effort(gens: pd.DataFrame, rankings: pd.DataFrame | None, preferences: pd.DataFrame) -> pd.DataFrame:
    """gens (metrics.per_generation) with queries / preferences / accuracy filled in for ranking runs
    (from `fresh(rankings)`) and the cumulative `equivalents` and `implied_pairs` for every run."""
    gens = gens.copy()
    keys = ["run", "generation"]
    per_pair = preferences.groupby(keys, observed=True).size().rename("pair_queries")
    gens = gens.merge(per_pair.reset_index(), on=keys, how="left")
    gens["pair_queries"] = gens["pair_queries"].fillna(0).astype("int64")
    gens["eq"] = gens["pair_queries"].astype(np.float64)
    gens["imp"] = gens["pair_queries"].astype(np.float64)
    if rankings is not None and len(rankings):
        f = rankings if "equivalents" in rankings else fresh(rankings)
        by = f.groupby(keys, observed=True).agg(
            q=("preference", "size"), e=("equivalents", "sum"), i=("implied_pairs", "sum"), acc=("accuracy", "mean")
        )
        gens = gens.merge(by.reset_index(), on=keys, how="left")
        ranked = gens["run"].isin(set(f["run"]))
        gens.loc[ranked, "queries"] = gens.loc[ranked, "q"].fillna(0).astype("int64")
        gens.loc[ranked, "accuracy"] = gens.loc[ranked, "acc"]
        gens.loc[ranked, "error_rate"] = 1.0 - gens.loc[ranked, "acc"]
        gens.loc[ranked, "eq"] = gens.loc[ranked, "e"].fillna(0)
        gens.loc[ranked, "imp"] = gens.loc[ranked, "i"].fillna(0)
        gens = gens.drop(columns=["q", "e", "i", "acc"])
    gens = gens.sort_values(keys)
    by_run = gens.groupby("run", observed=True)
    gens["preferences"] = by_run["queries"].cumsum()
    gens["equivalents"] = by_run["eq"].cumsum()
    gens["implied_pairs"] = by_run["imp"].cumsum()
    with np.errstate(divide="ignore", invalid="ignore"):
        gens["preference_rate"] = np.where(gens["preferences"] > 0, gens["episodes"] / gens["preferences"], np.nan)
    return gens.drop(columns=["pair_queries", "eq", "imp"]).reset_index(drop=True)


def eval_kendall(episodes: pd.DataFrame) -> pd.DataFrame:
    """run, generation, kendall: tau-b of predicted vs true return over each generation's eval episodes."""
    ev = episodes[(episodes["role"] == "eval") & np.isfinite(episodes["predicted_return"].to_numpy(dtype=np.float64))]
    rows = [
        {
            "run": run,
            "generation": g,
            "kendall": kendall_tau(e["predicted_return"].to_numpy(), e["true_return"].to_numpy()),
        }
        for (run, g), e in ev.groupby(["run", "generation"], observed=True)
    ]
    return pd.DataFrame(rows, columns=["run", "generation", "kendall"])


def _tail(frame: pd.DataFrame, value: str, n: int) -> pd.Series:
    """Per run, the mean of `value` over its last n generations (analysis.metrics.final's definition)."""
    frame = frame.dropna(subset=[value]).sort_values("generation", kind="stable")
    return frame.groupby("run", observed=True).tail(n).groupby("run", observed=True)[value].mean()


def _ece(confidence: np.ndarray, hit: np.ndarray, bins: int = 20) -> float:
    table = metrics.equal_count_bins(confidence, hit, bins)
    return (
        float((table["n"] * (table["accuracy"] - table["confidence"]).abs()).sum() / table["n"].sum())
        if len(table)
        else math.nan
    )


# settings a shape's own name already says (its query size and loss, grades, rate)
SHAPE_KEYS = ("query.k=", "query.top=", "train.ranking_loss=", "teacher.grades=", "teacher.name=graded", "schedule.")


def setting_label(shape: str, group: str) -> str:
    """The shape's name with the settings of its group (`analysis.tables.groups`) that the name does not
    say, so that runs differing in anything but the seed (a teacher, say) are never pooled."""
    parts = re.split(r", (?=[\w.]+=)", group.split(SEPARATOR, 1)[1]) if SEPARATOR in group else []
    extra = [p for p in parts if not p.startswith(SHAPE_KEYS)]
    return f"{shape} ({', '.join(extra)})" if extra else shape


def shape_labels(runs) -> list[str]:
    """Each run's row label: its shape's name, with `setting_label`'s settings only where two groups of
    a task share that name (labels stay short; rows still pool seeds only)."""
    base = [(r.metadata["task"], shape_label(r.config)) for r in runs]
    groups: dict[tuple[str, str], set[str]] = {}
    for key, r in zip(base, runs):
        groups.setdefault(key, set()).add(r.group)
    return [setting_label(b[1], r.group) if len(groups[b]) > 1 else b[1] for b, r in zip(base, runs)]


COLUMNS = (  # the per-run table's, in order
    "task",
    "shape",
    "seed",
    "final",
    "episodes",
    "preferences",
    "equivalents",
    "implied_pairs",
    "eval_kendall",
    "accuracy",
    "weighted_accuracy",
    "accuracy_oracle",
    "teacher_agreement",
    "kendall_given",
    "log_likelihood",
    "ece",
)
# the per-run columns `summary` averages over seeds (final and eval_kendall get a mean and an sd)
MEANS = tuple(c for c in COLUMNS if c not in ("task", "shape", "seed", "final", "episodes", "eval_kendall"))


def per_run(ds, gens: pd.DataFrame, ranked: pd.DataFrame, final_generations: int = finals.GENERATIONS) -> pd.DataFrame:
    """One row per model run (module docstring)."""
    runs = [r for r in ds.runs if r.metadata.get("ensemble")]  # model conditions
    g = gens[gens["run"].isin([r.run for r in runs])].dropna(subset=["mean_best8"])
    last = g.sort_values("generation").groupby("run", observed=True).tail(1).set_index("run")
    tau = eval_kendall(ds.episodes)
    out = pd.DataFrame(
        {
            "run": [r.run for r in runs],
            "task": [r.metadata["task"] for r in runs],
            "shape": shape_labels(runs),
            "seed": [int(r.metadata["seed"]) for r in runs],
        }
    ).set_index("run")
    out["final"] = _tail(g, "mean_best8", final_generations)
    for c in ("episodes", "preferences", "equivalents", "implied_pairs"):
        out[c] = last[c]
    out["eval_kendall"] = _tail(tau, "kendall", final_generations) if len(tau) else np.nan
    prefs = ds.preferences[ds.preferences["run"].isin(out.index) & (ds.preferences["label"] != "skip")]
    prob = prefs["prob_first"].to_numpy(np.float64)
    hit = correct(prob, prefs["label"].map(LABELS).astype(np.float64).to_numpy())
    hit_oracle = correct(prob, prefs["oracle_label"].map(LABELS).astype(np.float64).to_numpy())
    p = prefs.assign(
        hit=hit,
        hit_oracle=hit_oracle,
        agree=(prefs["label"] == prefs["oracle_label"]).astype(np.float64),
        conf=np.maximum(prefs["prob_first"], 1 - prefs["prob_first"]),
    )
    for run, pr in p.groupby("run", observed=True):
        out.loc[run, "accuracy"] = pr["hit"].mean()
        out.loc[run, "accuracy_oracle"] = pr["hit_oracle"].mean()
        out.loc[run, "teacher_agreement"] = pr["agree"].mean()
        out.loc[run, "weighted_accuracy"] = (
            weighted_accuracy(pr["hit"].to_numpy(), pr["grade"].to_numpy()) if (pr["grade"] > 0).any() else np.nan
        )
        out.loc[run, "ece"] = _ece(pr["conf"].to_numpy(), pr["hit"].to_numpy())
    for run, rk in ranked.groupby("run", observed=True):
        out.loc[run, "accuracy"] = rk["accuracy"].mean()  # over rankings: each ranking's implied pairs
        out.loc[run, "accuracy_oracle"] = rk["accuracy_oracle"].mean()
        out.loc[run, "teacher_agreement"] = rk["teacher_agreement"].mean()
        out.loc[run, "kendall_given"] = rk["kendall"].mean()
        out.loc[run, "log_likelihood"] = rk["log_likelihood"].mean()
        conf, hits = (
            np.concatenate([np.asarray(c, float) for c in rk["confidence"]] or [[]]),
            np.concatenate([np.asarray(h, float) for h in rk["hit"]] or [[]]),
        )
        out.loc[run, "ece"] = _ece(conf, hits)
    return out.reindex(columns=list(COLUMNS)).reset_index().sort_values(["task", "shape", "seed"], ignore_index=True)


def summary(runs: pd.DataFrame) -> pd.DataFrame:
    """Per task and shape: mean and sd over seeds of the final return and eval tau; means of the rest."""
    rows = []
    for (task, shape), r in runs.groupby(["task", "shape"], sort=True):
        row = {"task": task, "shape": shape, "runs": len(r), "seeds": ",".join(map(str, sorted(r["seed"])))}
        for c in ("final", "eval_kendall"):
            row[f"{c}_mean"], row[f"{c}_sd"] = r[c].mean(), r[c].std(ddof=1) if len(r) > 1 else np.nan
        for c in MEANS:
            row[c] = r[c].mean()
        rows.append(row)
    return pd.DataFrame(rows)


def _binary(shape: str) -> bool:
    return shape.startswith("pairs ")  # shape_label's binary pairs; graded ones start "graded pairs"


def against_pairs(runs: pd.DataFrame) -> pd.DataFrame:
    """Per task, every shape that is not binary pairs against every one that is (rows in shape order):
    n, effect = mean final(shape) - mean final(pairs), ci_low/ci_high, p and verdict. Whether the two
    asked equal effort is the experiment's design (conf/experiment/feedback_shapes.yaml), not checked."""
    rows = []
    for task, t in runs.groupby("task", sort=True):
        finals_by = {shape: r["final"].to_numpy(np.float64) for shape, r in t.groupby("shape", sort=True)}
        for shape, x in finals_by.items():
            for against, y in finals_by.items():
                if not _binary(shape) and _binary(against):
                    rows.append(
                        {"task": task, "shape": shape, "against": against, **verdicts.two_sample(x, y).columns()}
                    )
    return pd.DataFrame(rows, columns=["task", "shape", "against", "n", "effect", "ci_low", "ci_high", "p", "verdict"])


def reach(gens: pd.DataFrame, runs: pd.DataFrame, levels: dict[str, float]) -> pd.DataFrame:
    """Per task and shape: each effort count when a run's mean-of-best-8 (rolling mean over REACH_SMOOTH
    generations) first reached the task's level; mean and sd over the runs that did."""
    g = gens.merge(runs[["run", "shape"]], on="run").sort_values(["run", "generation"])
    g["smoothed"] = g.groupby("run")["mean_best8"].transform(lambda s: s.rolling(REACH_SMOOTH, min_periods=1).mean())
    rows = []
    for (task, shape), t in g.groupby(["task", "shape"], sort=True):
        level = levels.get(task, math.nan)
        hits = [r[r["smoothed"] >= level].head(1) for _, r in t.groupby("run")]
        hit = pd.concat([h for h in hits if len(h)]) if any(len(h) for h in hits) else t.iloc[:0]
        row = {"task": task, "shape": shape, "level": level, "runs": len(hits), "reached": len(hit)}
        for c in ("episodes", "preferences", "equivalents", "implied_pairs"):
            row[f"{c}_mean"] = hit[c].mean() if len(hit) else np.nan
            row[f"{c}_sd"] = hit[c].std(ddof=1) if len(hit) > 1 else np.nan
        rows.append(row)
    return pd.DataFrame(rows)


def compute(
    ds, gens: pd.DataFrame, levels: dict[str, float] | None = None, final_generations: int = finals.GENERATIONS
) -> dict[str, pd.DataFrame] | None:
    """The section's tables, or None when no run asked rankings or graded pairs."""
    configs = [r.config for r in ds.runs]
    if not any(c.get("query", {}).get("k", 2) > 2 or c.get("teacher", {}).get("grades") for c in configs):
        return None
    ranked = ds.tables.get("rankings")
    ranked = fresh(ranked) if ranked is not None and len(ranked) else pd.DataFrame(columns=["run"])
    runs = per_run(ds, gens, ranked, final_generations)
    g = gens.merge(runs[["run", "shape"]], on="run").rename(columns={"shape": "variant"})
    curves = {x: metrics.curves(g, "mean_best8", x=x, by=["task", "variant"]) for x in ("equivalents", "implied_pairs")}
    return {
        "runs": runs,
        "summary": summary(runs),
        "against_pairs": against_pairs(runs),
        "reach": reach(gens, runs, {**LEVELS, **(levels or {})}),
        "curve_equivalents": curves["equivalents"],
        "curve_implied_pairs": curves["implied_pairs"],
    }
