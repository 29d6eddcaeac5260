"""Final mean-of-best-8 per task, condition and the values of any config keys (the `analysis.variants` command)."""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from analysis.cli import UsageError
from analysis.metrics import final as final_def
from analysis.tables.cache import Cache
from analysis.tables.dataset import load_dir


def _get(config: dict, dotted: str):
    for part in dotted.split("."):
        config = config[part]
    return config


def finals(
    dirs: list[Path],
    keys: list[str],
    episodes: int | None = None,
    last: int = final_def.GENERATIONS,
    cache: Cache | None = Cache(),
) -> pd.DataFrame:
    """One row per run: task, condition, seed, the keys' values, episodes (where measured), final.
    UsageError naming the log when a folder holds logs but none readable; cache: as for
    `analysis.tables.load.load_run`."""
    rows = []
    for d in dirs:
        ds = load_dir(d, tables=("generations",), progress=False, cache=cache)
        if ds.bad and not ds.runs:
            raise UsageError(
                ds.bad[0].reason
                if len(ds.bad) == 1
                else f"{d}: none of its {len(ds.bad)} log.mcap files is a readable pbrl log (first: {ds.bad[0].reason})"
            )
        for run in ds.runs:
            g = run.tables["generations"].sort_values("generation")
            if episodes is not None:
                if not len(g) or g["episodes"].iloc[-1] < episodes:
                    continue  # this run never got that far
                g = g[g["episodes"] <= episodes]
            tail = g.tail(last)
            row = {
                "task": run.metadata["task"],
                "condition": run.metadata["condition"],
                "seed": int(run.metadata["seed"]),
            }
            row |= {k: _get(run.config, k) for k in keys}
            row |= {
                "episodes": int(tail["episodes"].iloc[-1]),
                "final": float(tail["mean_best8"].mean()),
                "run": str(run.path),
            }
            rows.append(row)
    return pd.DataFrame(rows)


def summarise(per_run: pd.DataFrame, keys: list[str]) -> pd.DataFrame:
    """Mean, sd, q25, q75 and n of `final` per task, condition and key values."""
    by = ["task", "condition", *keys]
    out = per_run.groupby(by, dropna=False).agg(
        n=("final", "size"),
        mean=("final", "mean"),
        sd=("final", "std"),
        q25=("final", lambda x: x.quantile(0.25)),
        q75=("final", lambda x: x.quantile(0.75)),
        median=("final", "median"),
        episodes=("episodes", "max"),
    )
    return out.reset_index()
