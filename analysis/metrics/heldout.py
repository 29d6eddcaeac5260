"""Held-out diagnostics of the return model, and the model's training curves (drawn by
`analysis.figures.predictions`, shown by `analysis.report.heldout`).

The eval episodes are never shown to the model or the teacher; in model conditions the log carries
the model's predicted return for each of them (`/episode.predicted_return`, computed with the model
that selected that generation). From them:

    eval_scatter     the last generation's eval episodes of every run: predicted against true return
    rank_correlation per run and generation, Spearman's rank correlation between predicted and true
                     return over that generation's eval episodes (ties get their mean rank)
    smooth           a per-run rolling mean over N generations, for noisy curves (`--smooth N`)

Logs written before eval episodes got a prediction have NaN there; they contribute nothing.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from analysis.metrics import paper as metrics

IDENT = ["run", "task", "condition", "group", "seed"]


def eval_predictions(episodes: pd.DataFrame) -> pd.DataFrame:
    """Eval episodes with a finite predicted return: IDENT, generation, episode, predicted_return, true_return."""
    ev = episodes[(episodes["role"] == "eval") & np.isfinite(episodes["predicted_return"].to_numpy(dtype=np.float64))]
    return ev[IDENT + ["generation", "episode", "predicted_return", "true_return"]].reset_index(drop=True)


def eval_scatter(episodes: pd.DataFrame) -> pd.DataFrame:
    """The eval predictions of each run's last generation that has them."""
    ev = eval_predictions(episodes)
    if ev.empty:
        return ev
    last = ev.groupby("run", observed=True)["generation"].transform("max")
    return ev[ev["generation"] == last].reset_index(drop=True)


def rank_correlation(episodes: pd.DataFrame, gens: pd.DataFrame) -> pd.DataFrame:
    """IDENT, generation, episodes (training episodes so far, from `gens`), rank_correlation: Spearman's ρ
    of each generation's eval episodes (NaN where either side is constant)."""
    ev = eval_predictions(episodes)
    cols = IDENT + ["generation", "episodes", "rank_correlation"]
    if ev.empty:
        return pd.DataFrame(columns=cols)
    keys = ["run", "generation"]
    g = ev.groupby(keys, observed=True)
    ev = ev.assign(rp=g["predicted_return"].rank(method="average"), rt=g["true_return"].rank(method="average"))
    g = ev.groupby(keys, observed=True)
    ev = ev.assign(dp=ev["rp"] - g["rp"].transform("mean"), dt=ev["rt"] - g["rt"].transform("mean"))
    ev = ev.assign(pt=ev["dp"] * ev["dt"], pp=ev["dp"] ** 2, tt=ev["dt"] ** 2)
    sums = ev.groupby(keys, observed=True)[["pt", "pp", "tt"]].sum()
    with np.errstate(divide="ignore", invalid="ignore"):
        rho = sums["pt"] / np.sqrt(sums["pp"] * sums["tt"])
    rho = rho.where((sums["pp"] > 0) & (sums["tt"] > 0))
    out = ev.groupby(keys, observed=True)[IDENT[1:]].first().assign(rank_correlation=rho).reset_index()
    out = out.merge(gens[["run", "generation", "episodes"]], on=keys, how="left")
    return out[cols]


def smooth(frame: pd.DataFrame, columns: list[str], n: int) -> pd.DataFrame:
    """Each column replaced by its rolling mean over the last n generations of the same run (NaNs skipped;
    n <= 1: unchanged)."""
    if n <= 1 or frame.empty:
        return frame
    frame = frame.sort_values(["run", "generation"]).copy()
    for col in columns:
        if col in frame:
            frame[col] = frame.groupby("run", observed=True)[col].transform(
                lambda s: s.rolling(n, min_periods=1).mean()
            )
    return frame


def compute(
    episodes: pd.DataFrame, gens: pd.DataFrame, smooth_n: int = 1, points: int = 2000
) -> dict[str, pd.DataFrame]:
    """The diagnostics' tables: eval_scatter, rank_correlation (per generation), and the curves
    (mean and IQR over runs against training episodes) of rank correlation, fresh accuracy and loss."""
    rank = rank_correlation(episodes, gens)
    model_gens = gens[gens["loss"].notna() | gens["accuracy"].notna()]
    sm = smooth(model_gens, ["accuracy", "loss"], smooth_n)
    sm_rank = smooth(rank, ["rank_correlation"], smooth_n)
    return {
        "eval_scatter": eval_scatter(episodes),
        "rank_correlation": rank,
        "rank_correlation_curves": metrics.curves(sm_rank, "rank_correlation", points=points)
        if len(rank)
        else _no_curves(),
        "accuracy_curves": metrics.curves(sm, "accuracy", points=points) if len(sm) else _no_curves(),
        "loss_curves": metrics.curves(sm, "loss", points=points) if len(sm) else _no_curves(),
    }


def _no_curves() -> pd.DataFrame:
    return pd.DataFrame(columns=[*metrics.GROUP, "episodes", "mean", "q25", "q75", "runs"])
