"""The paper's metrics, recomputed from the raw records (the tables of `analysis.tables.load`).

Every function takes the concatenated tables (with a `run` column) and returns a DataFrame with one
row per run and generation / model round / bin, and the run-identity columns where useful.

    per_generation   mean-of-best-8 (eval episodes' true returns), training episodes and
                     preferences so far, preference accuracy, loss, preference rate
    outcomes         each preference's correctness and confidence
    calibration      equal-count confidence bins against fraction correct (Figure 3)
    model_metrics    error rate and loss per group: pooled mean and IQR between seeds (Figure 4)
    curves           a metric over training episodes, aligned across runs: mean and IQR over seeds (Figure 2)

Groups (`GROUP`) are the task, condition and `group` (`analysis.tables.groups`): runs are pooled only over
seeds. Where a group holds two runs of one seed (a copy of a log), they are averaged into one seed
before any spread is taken, so a band or error bar is always between seeds.
"""

from __future__ import annotations

import warnings

import numpy as np
import pandas as pd

from analysis.metrics import final as finals
from analysis.metrics.quantiles import nanquantile
from analysis.tables.load import IDENTITY
from pbrl.models.rank_math import LABELS, correct

GROUP = ["task", "condition", "group"]


def outcomes(preferences: pd.DataFrame) -> pd.DataFrame:
    """The preferences with `target` (1 first, 0 second, 0.5 tie, NaN skip), `correct` (1, 0, 0.5 at p = 0.5,
    NaN for ties and skips: pbrl.models.rank_math.correct) and `confidence` = max(p, 1 - p) of prob_first."""
    out = preferences.copy()
    p = out["prob_first"].to_numpy(dtype=np.float64)
    out["target"] = out["label"].map(LABELS).astype(np.float64)
    out["correct"] = np.where(out["label"] == "skip", np.nan, correct(p, out["target"].to_numpy()))  # a skip: no label
    out["confidence"] = np.maximum(p, 1.0 - p)
    return out


def per_generation(episodes: pd.DataFrame, preferences: pd.DataFrame, models: pd.DataFrame) -> pd.DataFrame:
    """One row per run and generation (every generation that has episodes), recomputed from records.

    Columns: identity, generation, episodes (training episodes so far, this generation included),
    eval_episodes, mean_best8 (mean true return of the generation's eval episodes), queries (this
    generation's preferences), preferences (so far), accuracy (of this generation's queries, from
    prob_first at the moment of asking; NaN without a countable query), error_rate = 1 - accuracy,
    loss (the model round's mean training loss; NaN without a model), preference_rate (training
    episodes per preference so far; NaN before the first preference).
    """
    ident = [c for c in IDENTITY if c in episodes and c != "run"]
    keys = ["run", "generation"]
    train = episodes["role"] != "eval"
    counts = episodes[train].groupby(keys, observed=True).size().rename("train_episodes")
    evals = episodes[~train].groupby(keys, observed=True)["true_return"].agg(["mean", "size"])
    evals.columns = ["mean_best8", "eval_episodes"]
    frame = episodes.groupby(keys, observed=True)[ident].first()
    frame = frame.join(counts).join(evals)
    frame["train_episodes"] = frame["train_episodes"].fillna(0).astype("int64")
    frame["eval_episodes"] = frame["eval_episodes"].fillna(0).astype("int64")
    frame["episodes"] = frame.groupby(level="run")["train_episodes"].cumsum()

    prefs = outcomes(preferences)
    by_gen = prefs.groupby(keys, observed=True)
    frame = frame.join(by_gen.size().rename("queries")).join(by_gen["correct"].mean().rename("accuracy"))
    frame["queries"] = frame["queries"].fillna(0).astype("int64")
    frame["preferences"] = frame.groupby(level="run")["queries"].cumsum()
    frame["error_rate"] = 1.0 - frame["accuracy"]
    frame = frame.join(models.set_index(keys)["loss"].astype(np.float64))
    with np.errstate(divide="ignore", invalid="ignore"):
        frame["preference_rate"] = np.where(frame["preferences"] > 0, frame["episodes"] / frame["preferences"], np.nan)
    return frame.drop(columns="train_episodes").reset_index()


def preference_rate(gens: pd.DataFrame, window: int = 50) -> pd.DataFrame:
    """Training episodes per preference over time, per run: the cumulative rate (episodes so far /
    preferences so far) and the rate over the last `window` generations (Δepisodes / Δpreferences).

    gens: the output of `per_generation`. Returns its identity, generation, episodes and
    preferences columns with `rate_cumulative` and `rate_window`; runs without preferences are left out.
    """
    out = []
    for _, g in gens[gens.groupby("run")["preferences"].transform("max") > 0].groupby("run", sort=False):
        g = g.sort_values("generation").copy()
        d_ep = g["episodes"] - g["episodes"].shift(window, fill_value=0)
        d_pref = g["preferences"] - g["preferences"].shift(window, fill_value=0)
        g["rate_cumulative"] = g["preference_rate"]
        g["rate_window"] = np.where(d_pref > 0, d_ep / d_pref.where(d_pref > 0, 1), np.nan)
        out.append(g)
    cols = [c for c in gens.columns if c not in ("rate_cumulative", "rate_window")] + ["rate_cumulative", "rate_window"]
    return pd.concat(out, ignore_index=True) if out else pd.DataFrame(columns=cols)


def run_summary(
    gens: pd.DataFrame, preferences: pd.DataFrame, models: pd.DataFrame, final_generations: int = finals.GENERATIONS
) -> pd.DataFrame:
    """One row per run: generations, episodes, preferences, final_mean_best8 (`analysis.metrics.final`),
    accuracy and error rate over all the run's queries, mean loss over its rounds, and training
    episodes per preference."""
    last = gens.sort_values("generation").groupby("run", sort=False).tail(1).set_index("run")
    ident = [c for c in IDENTITY if c in gens and c != "run"]
    out = last[ident].copy()
    out["generations"] = gens.groupby("run")["generation"].nunique()
    out["episodes"] = last["episodes"]
    out["preferences"] = last["preferences"]
    out["final_mean_best8"] = finals.per_run(gens, final_generations).set_index("run")["final"]
    prefs = outcomes(preferences)
    out["accuracy"] = prefs.groupby("run", observed=True)["correct"].mean()
    out["error_rate"] = 1.0 - out["accuracy"]
    out["loss"] = models.groupby("run", observed=True)["loss"].mean() if len(models) else np.nan
    out["preference_rate"] = np.where(
        out["preferences"] > 0, out["episodes"] / out["preferences"].where(out["preferences"] > 0, 1), np.nan
    )
    return out.reset_index().sort_values(["task", "condition", "seed", "run"], ignore_index=True)


def equal_count_bins(confidence: np.ndarray, hit: np.ndarray, bins: int = 20) -> pd.DataFrame:
    """Sort predictions by confidence and cut them into `bins` consecutive groups whose sizes differ by
    at most one (fewer bins when there are fewer predictions). confidence, hit: (N,); NaN hits
    (ties) are dropped first.

    Returns one row per bin: bin, n, confidence (mean), confidence_min, confidence_max, accuracy
    (mean hit = fraction correct, p = 0.5 counting half).
    """
    confidence, hit = np.asarray(confidence, dtype=np.float64), np.asarray(hit, dtype=np.float64)
    keep = ~np.isnan(hit)
    confidence, hit = confidence[keep], hit[keep]
    order = np.argsort(confidence, kind="stable")
    confidence, hit = confidence[order], hit[order]
    rows = []
    sections = min(bins, len(confidence))  # no answered preference: no bin (array_split refuses 0)
    for b, idx in enumerate(np.array_split(np.arange(len(confidence)), sections) if sections else ()):
        rows.append(
            {
                "bin": b,
                "n": len(idx),
                "confidence": confidence[idx].mean(),
                "confidence_min": confidence[idx].min(),
                "confidence_max": confidence[idx].max(),
                "accuracy": hit[idx].mean(),
            }
        )
    return pd.DataFrame(rows, columns=["bin", "n", "confidence", "confidence_min", "confidence_max", "accuracy"])


def calibration(preferences: pd.DataFrame, bins: int = 20, by: list[str] = GROUP) -> pd.DataFrame:
    """Figure 3: equal-count calibration bins of every prediction, accumulated over all runs of each
    `by` group. Returns the `by` columns, `runs` (how many runs contributed) and `equal_count_bins`'s."""
    prefs = outcomes(preferences)
    parts = []
    for key, g in prefs.groupby(by, observed=True, sort=True):
        table = equal_count_bins(g["confidence"].to_numpy(), g["correct"].to_numpy(), bins)
        for i, (col, value) in enumerate(zip(by, _key(key))):
            table.insert(i, col, value)
        table.insert(len(by), "runs", g["run"].nunique())
        parts.append(table)
    cols = list(by) + ["runs", "bin", "n", "confidence", "confidence_min", "confidence_max", "accuracy"]
    return pd.concat(parts, ignore_index=True) if parts else pd.DataFrame(columns=cols)


def model_metrics(preferences: pd.DataFrame, models: pd.DataFrame, by: list[str] = GROUP) -> pd.DataFrame:
    """Figure 4: per `by` group and metric (error_rate, loss): `mean` over all records pooled (every
    query of every run; every model round of every run), `q25`/`q75` between the seeds' own means,
    `runs` (seeds), `records`."""
    prefs = outcomes(preferences)
    rows = []
    for metric, frame, col in (("error_rate", prefs, "correct"), ("loss", models, "loss")):
        if not len(frame):
            continue
        values = 1.0 - frame[col] if metric == "error_rate" else frame[col]
        frame = frame.assign(_v=values)
        for key, g in frame.groupby(by, observed=True, sort=True):
            per_run = (
                g.groupby("seed" if "seed" in g else "run", observed=True)["_v"].mean().dropna()
            )  # one mean per seed
            rows.append(
                {
                    **dict(zip(by, _key(key))),
                    "metric": metric,
                    "mean": g["_v"].mean(),
                    "q25": per_run.quantile(0.25) if len(per_run) else np.nan,
                    "q75": per_run.quantile(0.75) if len(per_run) else np.nan,
                    "runs": len(per_run),
                    "records": int(g["_v"].notna().sum()),
                }
            )
    return pd.DataFrame(rows, columns=list(by) + ["metric", "mean", "q25", "q75", "runs", "records"])


def curves(
    gens: pd.DataFrame,
    y: str = "mean_best8",
    x: str = "episodes",
    by: list[str] = GROUP,
    points: int | None = 2000,
    median: bool = False,
) -> pd.DataFrame:
    """Figure 2: `y` against `x` per `by` group: mean over seeds with the interquartile range.

    Runs can have different x grids and lengths: each run is linearly interpolated onto the group's
    grid (the union of the runs' x values, thinned to about `points` values when longer) and is
    NaN beyond its own last x, so the statistics at each x use the runs that reached it (`runs`:
    how many seeds; runs of one seed are averaged into one first).
    Returns `by` columns, x, mean, q25, q75, runs (and median after mean when `median`: Figure 2's line).
    """
    parts = []
    for key, g in gens.dropna(subset=[y]).groupby(by, observed=True, sort=True):
        grid = np.unique(g[x].to_numpy(dtype=np.float64))
        if points is not None and len(grid) > points:
            grid = np.unique(np.concatenate([grid[:: int(np.ceil(len(grid) / points))], grid[-1:]]))
        seeds: dict[object, list[np.ndarray]] = {}
        for _, r in g.groupby("run", observed=True):
            r = r.sort_values(x)
            xs, ys = r[x].to_numpy(dtype=np.float64), r[y].to_numpy(dtype=np.float64)
            v = np.interp(grid, xs, ys)
            v[(grid < xs[0]) | (grid > xs[-1])] = np.nan
            seeds.setdefault(r["seed"].iloc[0] if "seed" in r else r["run"].iloc[0], []).append(v)
        with warnings.catch_warnings():  # all-NaN columns cannot occur: every grid x is some run's x
            warnings.simplefilter("ignore", RuntimeWarning)
            values = np.vstack([np.nanmean(np.vstack(vs), axis=0) for vs in seeds.values()])
            present = ~np.isnan(values)
            mean = np.nanmean(values, axis=0)
            q25, q50, q75 = nanquantile(values, [0.25, 0.5, 0.75])
        table = pd.DataFrame(
            {x: grid, "mean": mean, "median": q50, "q25": q25, "q75": q75, "runs": present.sum(axis=0)}
        )
        if not median:
            table = table.drop(columns="median")
        for i, (col, value) in enumerate(zip(by, _key(key))):
            table.insert(i, col, value)
        parts.append(table)
    cols = list(by) + [x, "mean", *(["median"] if median else []), "q25", "q75", "runs"]
    return pd.concat(parts, ignore_index=True) if parts else pd.DataFrame(columns=cols)


def _key(key) -> tuple:
    return key if isinstance(key, tuple) else (key,)
