"""Figure 3's calibration on fresh pairs and on trained pairs (the `analysis.calibration_trained` command)."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pandas as pd

from analysis.metrics import paper as metrics
from analysis.tables.dataset import load_dir
from pbrl.job import artifacts
from pbrl.models import model_input


def trained_predictions(path: Path, run) -> pd.DataFrame:
    """The run's answered queries with `prob_first` replaced by the trained model's (module docstring)."""
    prefs = run.tables["preferences"]
    prefs = prefs[prefs["label"] != "skip"]
    saved = artifacts.generations(path)
    if prefs.empty or not saved:
        return prefs.iloc[0:0]
    ep = run.tables["episodes"].set_index("episode")
    out = []
    lower = -1
    for g in saved:
        batch = prefs[(prefs["generation"] > lower) & (prefs["generation"] <= g)]
        lower = g
        if batch.empty:
            continue
        art = artifacts.load(path, g)
        model, mode = artifacts.model_from(art), artifacts.model_input_of(art)
        pred = {}
        for side in ("episode_a", "episode_b"):
            rows = ep.loc[batch[side].to_numpy()]
            x, lengths = _features(rows, mode)
            pred[side] = artifacts.predict_returns(model, x, lengths)
        batch = batch.copy()
        batch["prob_first"] = 1.0 / (1.0 + np.exp(pred["episode_b"] - pred["episode_a"]))  # equation (2)
        out.append(batch)
    return pd.concat(out) if out else prefs.iloc[0:0]


def _features(rows: pd.DataFrame, mode: str) -> tuple[np.ndarray, np.ndarray]:
    """Logged episodes (their array columns) -> the model's input, zero-padded to the longest."""
    n, t = len(rows), int(rows["steps"].max())
    obs = np.zeros((n, t, int(rows["obs_dim"].iloc[0])), dtype=np.float32)
    act = np.zeros((n, t, int(rows["act_dim"].iloc[0])), dtype=np.float32)
    for i, (o, a) in enumerate(zip(rows["observations"], rows["actions"])):
        obs[i, : len(o)], act[i, : len(a)] = o, a
    final = None if mode == "obs_action" else np.stack(list(rows["final_observation"]))
    return model_input.features(mode, obs, act, final, rows["steps"].to_numpy())


def expected_calibration_error(bins: pd.DataFrame) -> float:
    return float((bins["n"] * (bins["accuracy"] - bins["confidence"]).abs()).sum() / bins["n"].sum())


def both_curves(folder: Path, bins: int = 20) -> pd.DataFrame:
    fresh, trained = [], []
    ds = load_dir(folder, arrays=True, want_arrays=lambda g, role: role != "eval", progress=False)
    for bad in ds.bad:
        print(f"skipped: {bad.reason}", file=sys.stderr)
    for run in ds.runs:
        if not run.complete or not run.metadata["kernel_size"]:
            continue
        ident = {k: run.identity[k] for k in ("run", "task", "condition", "group")}
        fresh.append(run.tables["preferences"].assign(**ident))
        trained.append(trained_predictions(run.path, run).assign(**ident))
    parts = []
    for name, frames in (("fresh", fresh), ("trained", trained)):
        if frames:
            parts.append(metrics.calibration(pd.concat(frames, ignore_index=True), bins).assign(set=name))
    return pd.concat(parts, ignore_index=True) if parts else pd.DataFrame()
