"""`python -m analysis.stuck DIR [--below X] [--window N]`: why model runs get stuck, from their logs.

For every model run under DIR (complete logs only) it prints one line: final, stuck or not (final
below `--below`, default -0.6: the Copy Memory criterion of issue 19), and, for each stuck run, what
its log says happened, window by window of `--window` generations (default 250):

    best8      mean-of-best-8 (the eval episodes' true return)
    fresh_acc  the model's accuracy on each window's queries before training on them
    loss       the mean Bradley-Terry training loss
    prefs      preferences asked in the window
    rho_train  Spearman's rank correlation of predicted and true return over each generation's 32
               training episodes (what selection ranks), the window's mean
    spread     the sd of true returns within a generation's training episodes (what the teacher
               has to tell apart), the window's mean

and the stuck policy step by step: the mean action and the mean reward per step of the eval
episodes of the run's last `--window` generations. `stuck_at` is the first generation after which
the run's 100-generation rolling mean-of-best-8 never rose by more than 0.05 again.

Writes `--csv PATH` (the windows of every run) when asked.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import pandas as pd

from analysis.metrics.stuck import FINAL_GENERATIONS, per_step, stuck_at, windows
from analysis.tables.dataset import load_dir
from analysis.tables.load import find_logs


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m analysis.stuck", description=__doc__.split("\n\n")[0])
    p.add_argument("folder", type=Path)
    p.add_argument(
        "--below", type=float, default=-0.6, help="a run is stuck when its final is below this (default -0.6)"
    )
    p.add_argument("--window", type=int, default=250, help="generations per row (default 250)")
    p.add_argument("--csv", type=Path, default=None, help="write every run's windows here")
    args = p.parse_args(argv)
    if args.window < 1:
        p.error(f"--window {args.window}: must be >= 1")
    try:
        find_logs(args.folder)  # a missing folder: one line
    except FileNotFoundError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    ds = load_dir(args.folder, arrays=True, want_arrays=lambda g, role: role == "eval", progress=False)
    for bad in ds.bad:
        print(f"skipped: {bad.reason}", file=sys.stderr)
    tables = []
    for run in ds.runs:
        if not run.complete or not run.metadata["kernel_size"]:
            continue
        gens = run.tables["generations"].set_index("generation")["mean_best8"]
        final = float(gens.iloc[-FINAL_GENERATIONS:].mean())
        stuck = final < args.below
        w = windows(run, args.window)
        w.insert(0, "run", run.run)
        tables.append(w)
        print(
            f"{run.run}: final {final:.3f} ({'STUCK' if stuck else 'ok'}), stuck_at generation {stuck_at(gens)}, "
            f"{int(run.tables['generations']['preferences'].iloc[-1])} preferences"
        )
        if stuck:
            with pd.option_context("display.width", 160, "display.max_columns", 20, "display.precision", 3):
                print(w.to_string(index=False))
                print("the stuck policy, eval episodes of the last window:")
                print(per_step(run, args.window).to_string(index=False))
    if args.csv is not None and tables:
        pd.concat(tables).to_csv(args.csv, index=False)
    return 0
