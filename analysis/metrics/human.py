"""Human labels in the report: how often a person agrees with the oracle and with the model.

Two sources: /preference records of runs with `teacher=human` (source `human`), and labels files
written by `analysis.label` (any *.mcap under the report's folder with a `pbrl_labels` record).
Per task, origin (`live` run or `offline` labels file) and labeler, and over all labelers:

    human_oracle   fraction of answers (skips left out) equal to the oracle's label (first | second | tie)
    human_model    agreement of the answer with the source model's P(first) at the moment of asking:
                   1 where p favours the answer, 0 where it favours the other, 0.5 at p = 0.5 exactly;
                   skips, ties and pairs without a model left out (as accuracy is everywhere else)
"""

from __future__ import annotations

import numpy as np
import pandas as pd

COLUMNS = [
    "task",
    "origin",
    "labeler",
    "answers",
    "skips",
    "ties",
    "human_oracle",
    "human_model",
    "model_pairs",
    "median_response_s",
]


def answers(ds) -> pd.DataFrame:
    """Every human answer: task, origin, labeler, label, oracle_label, prob_first, response_s."""
    cols = ["task", "origin", "labeler", "label", "oracle_label", "prob_first", "response_s"]
    parts = []
    p = ds.preferences
    if len(p) and "source" in p:
        live = p[p["source"] == "human"].assign(origin="live")
        parts.append(live[[c for c in cols]])
    offline = ds.tables.get("labels")
    if offline is not None and len(offline):
        parts.append(offline.assign(origin="offline")[cols])
    if not parts:
        return pd.DataFrame(columns=cols)
    out = pd.concat(parts, ignore_index=True)
    out["task"] = out["task"].astype(str)
    out["labeler"] = out["labeler"].astype(str)
    return out


def agreement(frame: pd.DataFrame) -> pd.DataFrame:
    """One row per (task, origin, labeler) and per (task, origin) over all labelers (labeler `all`)."""
    rows = []
    if frame.empty:
        return pd.DataFrame(columns=COLUMNS)
    groups = [((t, o, lab), g) for (t, o, lab), g in frame.groupby(["task", "origin", "labeler"])]
    groups += [((t, o, "all"), g) for (t, o), g in frame.groupby(["task", "origin"])]
    for (task, origin, labeler), g in sorted(groups, key=lambda x: (x[0][0], x[0][1], x[0][2] == "all", x[0][2])):
        given = g[g["label"] != "skip"]
        decided = given[given["label"].isin(["first", "second"]) & np.isfinite(given["prob_first"].astype(float))]
        p = decided["prob_first"].to_numpy(dtype=float)
        first = (decided["label"] == "first").to_numpy()
        model = np.where(p == 0.5, 0.5, ((p > 0.5) == first).astype(float))
        rows.append(
            {
                "task": task,
                "origin": origin,
                "labeler": labeler,
                "answers": len(g),
                "skips": int((g["label"] == "skip").sum()),
                "ties": int((given["label"] == "tie").sum()),
                "human_oracle": float((given["label"] == given["oracle_label"]).mean()) if len(given) else np.nan,
                "human_model": float(model.mean()) if len(model) else np.nan,
                "model_pairs": len(model),
                "median_response_s": float(np.nanmedian(g["response_s"].astype(float)))
                if g["response_s"].notna().any()
                else np.nan,
            }
        )
    return pd.DataFrame(rows, columns=COLUMNS)
