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

Both count a prediction correct as the report does (`pbrl.models.rank_math.correct`; ties and
skips left out). Writes OUT/figure3_both.csv (task, condition, set, runs, bin, n, confidence,
accuracy, ...) and OUT/figure3_both.png, and prints each curve's expected calibration error
(the n-weighted mean |accuracy - confidence| over the bins).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from analysis.figures.trained_calibration import plot
from analysis.metrics.trained_calibration import both_curves, expected_calibration_error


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
