"""`python -m analysis.calibration_trained DIR -o OUT`: Figure 3 on fresh pairs and on trained pairs.

Figure 3 (20 points, each aggregating the same number of predictions, accumulated across all
episodes of the 8 runs) can be drawn on two sets of predictions, and the paper does not say which:

    fresh    each query's P(a > b) when it was asked, before the model trained on it: the logged
             `/preference.prob_first` (what `analysis.report`'s figure3 draws).
    trained  each query's P(a > b) by the model of the first checkpoint at or after the generation
             it was asked in (`pbrl/artifacts`, every `checkpoint.every` generations and at the end),
             which has trained on it: the pairs of generations (G_{k-1}, G_k] are predicted by the
             model saved after generation G_k, so each pair is predicted once, at most
             `checkpoint.every` generations after it joined the buffer.

Both count a prediction correct as the report does (`pbrl.models.bradley_terry.correct`; ties and
skips left out). Writes OUT/figure3_both.csv (task, condition, set, runs, bin, n, confidence,
accuracy, ...) and OUT/figure3_both.png, and prints each curve's expected calibration error
(the n-weighted mean |accuracy - confidence| over the bins).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import pandas as pd

from analysis import metrics
from analysis.load import LogError, find_logs, load_run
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
    for path in find_logs(folder):
        try:
            run = load_run(path, root=folder, arrays=True, want_arrays=lambda g, role: role != "eval")
        except LogError as err:
            print(f"skipped: {err}", file=sys.stderr)
            continue
        if not run.complete or not run.metadata["kernel_size"]:
            continue
        ident = {"run": run.run, "task": run.metadata["task"], "condition": run.metadata["condition"]}
        fresh.append(run.tables["preferences"].assign(**ident))
        trained.append(trained_predictions(path, run).assign(**ident))
    parts = []
    for name, frames in (("fresh", fresh), ("trained", trained)):
        if frames:
            parts.append(metrics.calibration(pd.concat(frames, ignore_index=True), bins).assign(set=name))
    return pd.concat(parts, ignore_index=True) if parts else pd.DataFrame()


def plot(curves: pd.DataFrame, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    tasks = sorted(curves["task"].unique())
    fig, axes = plt.subplots(1, len(tasks), figsize=(4.5 * len(tasks), 4), squeeze=False)
    for ax, task in zip(axes[0], tasks):
        for (cond, which), g in curves[curves["task"] == task].groupby(["condition", "set"]):
            ax.plot(
                g["confidence"],
                g["accuracy"],
                "o-" if which == "fresh" else "s--",
                ms=3,
                label=f"{cond}, {which} (ECE {expected_calibration_error(g):.3f})",
            )
        ax.plot([0.5, 1], [0.5, 1], ":", color="grey", lw=1)
        ax.set(title=task, xlabel="confidence", ylabel="fraction correct", xlim=(0.5, 1), ylim=(0.3, 1.02))
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m analysis.calibration_trained", description=__doc__.split("\n\n")[0])
    p.add_argument("folder", type=Path)
    p.add_argument("-o", "--out", type=Path, required=True)
    p.add_argument("--bins", type=int, default=20)
    args = p.parse_args(argv)
    if args.bins < 1:
        p.error(f"--bins {args.bins}: must be >= 1")
    try:
        curves = both_curves(args.folder, args.bins)
    except FileNotFoundError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    if curves.empty:
        print(f"error: {args.folder}: no complete model runs", file=sys.stderr)
        return 2
    args.out.mkdir(parents=True, exist_ok=True)
    curves.to_csv(args.out / "figure3_both.csv", index=False)
    plot(curves, args.out / "figure3_both.png")
    for (task, cond, which), g in curves.groupby(["task", "condition", "set"]):
        print(
            f"{task} {cond} {which}: {int(g['n'].sum())} predictions, {int(g['runs'].iloc[0])} runs, ECE {expected_calibration_error(g):.4f}"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
