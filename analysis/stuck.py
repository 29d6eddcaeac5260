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

import numpy as np
import pandas as pd

from analysis.load import LogError, find_logs, load_run

FINAL_GENERATIONS = 100


def _spearman(a: np.ndarray, b: np.ndarray) -> float:
    if len(a) < 3 or np.std(a) == 0 or np.std(b) == 0:
        return float("nan")
    ra, rb = pd.Series(a).rank().to_numpy(), pd.Series(b).rank().to_numpy()
    return float(np.corrcoef(ra, rb)[0, 1])


def stuck_at(best8: pd.Series, rise: float = 0.05, smooth: int = FINAL_GENERATIONS) -> int:
    """The first generation g after which the rolling mean never exceeds its value at g by more than `rise`."""
    rolling = best8.rolling(smooth, min_periods=1).mean().to_numpy()
    future_max = np.maximum.accumulate(rolling[::-1])[::-1]
    ok = np.nonzero(future_max - rolling <= rise)[0]
    return int(best8.index[ok[0]]) if len(ok) else int(best8.index[-1])


def windows(run, window: int) -> pd.DataFrame:
    """One row per `window` generations of a run (see the module docstring)."""
    ep, gens, models = run.tables["episodes"], run.tables["generations"], run.tables["models"]
    train = ep[ep["role"] != "eval"]
    per_gen = train.groupby("generation").apply(
        lambda g: pd.Series(
            {
                "rho_train": _spearman(g["predicted_return"].to_numpy(), g["true_return"].to_numpy()),
                "spread": float(g["true_return"].std()),
            }
        ),
        include_groups=False,
    )
    g = gens.set_index("generation")[["mean_best8", "preferences"]].join(per_gen)
    g = g.join(models.set_index("generation")[["fresh_accuracy", "loss", "queries"]])
    g["window"] = g.index // window
    out = g.groupby("window").agg(
        first=("mean_best8", lambda s: int(s.index.min())),
        best8=("mean_best8", "mean"),
        fresh_acc=("fresh_accuracy", "mean"),
        loss=("loss", "mean"),
        prefs=("queries", "sum"),
        rho_train=("rho_train", "mean"),
        spread=("spread", "mean"),
    )
    return out.reset_index(drop=True)


def per_step(run, last: int) -> pd.DataFrame:
    """The eval episodes of the run's last `last` generations, step by step: mean action (first
    action dimension) and mean reward."""
    ep = run.tables["episodes"]
    top = int(ep["generation"].max())
    ev = ep[(ep["role"] == "eval") & (ep["generation"] > top - last)]
    actions = np.stack([a[:, 0] for a in ev["actions"]])
    rewards = np.stack(list(ev["rewards"]))
    return pd.DataFrame(
        {
            "step": np.arange(actions.shape[1]),
            "action": actions.mean(0),
            "action_sd": actions.std(0),
            "reward": rewards.mean(0),
        }
    )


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
        logs = find_logs(args.folder)
    except FileNotFoundError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    tables = []
    for path in logs:
        try:
            run = load_run(path, root=args.folder, arrays=True, want_arrays=lambda g, role: role == "eval")
        except LogError as err:
            print(f"skipped: {err}", file=sys.stderr)
            continue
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


if __name__ == "__main__":
    sys.exit(main())
