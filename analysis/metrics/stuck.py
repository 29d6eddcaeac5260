"""Why model runs get stuck, from their tables (the `analysis.stuck` command prints them)."""

from __future__ import annotations

import numpy as np
import pandas as pd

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
