"""Footnote 15 measured: what the Copy Memory reward-model runs' policies do in their last 100
generations, from the logs alone (eval episodes' observations and actions).

    python results/paper/fn15.py /work/runs/paper -o results/paper/fn15.csv

Per run: the final (mean-of-best-8 over the last 100 generations), the cost of the silent first
half (steps 0-2: target 0) and of the copy (steps 3-6: target O_0..O_3), the correlation of each
copy action A_{3+k} with the observation it should repeat O_k, and what a constant 1/2 in the
second half would have cost on the same observations. The footnote's -1.0 is the best a
per-step model can reward (docs/method.md): silent first half, 1/2 on the zeros. A run above it
must repeat some of what it saw.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import pandas as pd

from analysis.tables.load import find_logs, load_run

LAST = 100


def measure(path: Path) -> dict:
    g_end = None
    run = load_run(path, tables=("generations",), cache=None)
    g_end = int(run.tables["generations"]["generation"].max()) + 1
    run = load_run(
        path,
        arrays=True,
        want_arrays=lambda g, role: role == "eval" and g >= g_end - LAST,
        tables=("episodes", "generations"),
        cache=None,
    )
    e = run.tables["episodes"]
    e = e[(e.role == "eval") & (e.generation >= g_end - LAST)]
    obs = np.stack([np.asarray(o, dtype=np.float64)[:, 0] for o in e.observations])  # (n, 7)
    act = np.stack([np.asarray(a, dtype=np.float64)[:, 0] for a in e.actions])  # (n, 7)
    silence = -np.abs(act[:, :3]).sum(1)
    copy = -np.abs(act[:, 3:] - obs[:, :4]).sum(1)
    half = -np.abs(0.5 - obs[:, :4]).sum(1)  # the constant-1/2 second half on these observations
    corr = [float(np.corrcoef(act[:, 3 + k], obs[:, k])[0, 1]) for k in range(4)]
    gens = run.tables["generations"]
    return {
        "run": str(path.parent.relative_to(path.parents[3])),
        "seed": int(run.metadata["seed"]),
        "condition": run.metadata["condition"],
        "final": float(gens[gens.generation >= g_end - LAST]["mean_best8"].mean()),
        "eval_return": float((silence + copy).mean()),
        "silence_cost": float(silence.mean()),
        "copy_cost": float(copy.mean()),
        "constant_half_copy_cost": float(half.mean()),
        **{f"corr_A{3 + k}_O{k}": c for k, c in enumerate(corr)},
        "mean_corr": float(np.mean(corr)),
    }


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("runs", type=Path)
    p.add_argument("-o", "--out", type=Path, required=True)
    p.add_argument("--conditions", default="reward_model,return_model,no_memory")
    args = p.parse_args(argv)
    rows = []
    for c in args.conditions.split(","):
        for log in find_logs(args.runs / "copy_memory" / c):
            rows.append(measure(log))
            print(rows[-1], file=sys.stderr)
    pd.DataFrame(rows).to_csv(args.out, index=False, float_format="%.4f")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
