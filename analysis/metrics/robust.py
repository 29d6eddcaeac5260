"""Between-run summaries for the figures, each statistic one that lies among the runs it summarises
(issue 29): every spread is between runs, and every centre is a statistic of the same per-run values.

                    (the mean of 8 runs can leave its own interquartile band when one run is stuck far
                    below; the median cannot)
    model_metrics   Figure 4: per group and metric, each run's own mean first (every query for the
                    error rate, every model round for the loss), then over runs: mean (the bar),
                    median, q25 / q75 (the whiskers), and pooled_mean (all records pooled, which weights
                    a run by how many queries it asked: the former bar)
    centred         the eval predictions with each run's mean predicted and mean true return
                    subtracted (the Bradley-Terry model fixes no offset: pooled, each run's offset
                    would smear the scatter)
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from analysis.metrics import paper as metrics

GROUP = metrics.GROUP


MODEL_COLUMNS = ["metric", "mean", "median", "q25", "q75", "pooled_mean", "runs", "records"]


def model_metrics(preferences: pd.DataFrame, models: pd.DataFrame, by: list[str] = GROUP) -> pd.DataFrame:
    """Figure 4's table: one row per `by` group and metric (error_rate, loss), statistics over the runs'
    own means (runs of one seed averaged into one first)."""
    rows = []
    sources = (("error_rate", metrics.outcomes(preferences) if len(preferences) else preferences, "correct"),)
    sources += (("loss", models, "loss"),)
    for metric, frame, col in sources:
        if not len(frame):
            continue
        frame = frame.assign(_v=1.0 - frame[col] if metric == "error_rate" else frame[col])
        for key, g in frame.groupby(by, observed=True, sort=True):
            per_run = g.groupby("seed" if "seed" in g else "run", observed=True)["_v"].mean().dropna()
            q25, median, q75 = per_run.quantile([0.25, 0.5, 0.75]) if len(per_run) else (np.nan,) * 3
            rows.append(
                {
                    **dict(zip(by, key if isinstance(key, tuple) else (key,))),
                    "metric": metric,
                    "mean": per_run.mean() if len(per_run) else np.nan,
                    "median": median,
                    "q25": q25,
                    "q75": q75,
                    "pooled_mean": g["_v"].mean(),
                    "runs": len(per_run),
                    "records": int(g["_v"].notna().sum()),
                }
            )
    return pd.DataFrame(rows, columns=list(by) + MODEL_COLUMNS)


def centred(scatter: pd.DataFrame) -> pd.DataFrame:
    """The eval predictions (run, predicted_return, true_return, ...) with `predicted_centred` and
    `true_centred`: each minus its run's mean over the rows given."""
    if scatter.empty:
        return scatter.assign(predicted_centred=[], true_centred=[])
    by_run = scatter.groupby("run", observed=True)
    return scatter.assign(
        predicted_centred=scatter["predicted_return"] - by_run["predicted_return"].transform("mean"),
        true_centred=scatter["true_return"] - by_run["true_return"].transform("mean"),
    )
