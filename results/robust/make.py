"""Issue 32 from the logs alone: why some return-model runs get stuck, and what each remedy does.

    python results/robust/make.py --defaults /work/runs/paper /work/runs/robust/defaults \\
        --remedy train_every_generation=/work/runs/robust/train_every_generation \\
        --remedy patience4=/work/runs/robust/patience4 --remedy children48=/work/runs/robust/children48 \\
        -o results/robust

Every folder holds <task>/return_model/seed<k>/log.mcap. A run's final is its mean-of-best-8 over
its last 100 generations (analysis.metrics.final's definition); it is stuck below -0.6 on Copy
Memory (the memoryless optimum is -1.25, the reward model's -1.0) and below -600 on Pendulum-xy.

Per generation of each run (binned into windows of 100 generations):
  fresh accuracy   the model's hits on the preferences it is asked before it trains on them (/model)
  held-out loss    their cross-entropy under the model's probability at the moment of asking
                   (/preference prob_first); the training loss is /model's loss
  rank corr        Spearman's rho between predicted and true returns over the generation's 32
                   training episodes (children and parents): does selection follow the true return
  spread           the sd of those 32 episodes' true returns
  rate             training episodes per preference asked in the window
Writes runs.csv (one row a run), curves.csv (a row a run and window), remedies.csv (a row a task
and setting: n, stuck fraction, mean, sd, median, exact rank-sum p against the defaults, preferences,
wall time), mechanism_<task>.png (stuck against good runs, median and IQR) and finals.png.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from analysis.metrics.stats import rank_sum_p
from analysis.tables.load import find_logs, load_run

LAST = 100
WINDOW = 100
STUCK = {"copy_memory": -0.6, "pendulum_xy": -600.0}
METRICS = ("fresh_accuracy", "rank_corr", "spread", "episodes_per_preference", "train_loss", "heldout_loss")


def _heldout_loss(prefs: pd.DataFrame) -> pd.Series:
    """-log P(the teacher's label) under the model's probability when asked; ties count half each."""
    p = prefs["prob_first"].clip(1e-12, 1 - 1e-12)
    target = prefs["label"].map({"first": 1.0, "second": 0.0, "tie": 0.5})
    return -(target * np.log(p) + (1 - target) * np.log(1 - p))


def per_generation(run) -> pd.DataFrame:
    eps = run.tables["episodes"]
    train = eps[eps.role.isin(["child", "parent"])][["generation", "true_return", "predicted_return"]].copy()
    train["rp"] = train.groupby("generation")["predicted_return"].rank()
    train["rt"] = train.groupby("generation")["true_return"].rank()
    by = train.groupby("generation")
    out = pd.DataFrame(
        {
            "rank_corr": by.apply(lambda d: d["rp"].corr(d["rt"]), include_groups=False),
            "spread": by["true_return"].std(),
            "train_episodes": by.size(),
        }
    )
    models = run.tables["models"].set_index("generation")
    out["fresh_accuracy"] = models["fresh_accuracy"]
    out["train_loss"] = models["loss"]
    out["queries"] = models["queries"]
    prefs = run.tables["preferences"]
    answered = prefs[prefs.label.isin(["first", "second", "tie"])]
    out["heldout_loss"] = _heldout_loss(answered).groupby(answered["generation"]).mean()
    gens = run.tables["generations"].set_index("generation")
    out["mean_best8"] = gens["mean_best8"]
    return out


def windows(gen: pd.DataFrame) -> pd.DataFrame:
    w = gen.groupby(gen.index // WINDOW)
    out = w[["fresh_accuracy", "rank_corr", "spread", "train_loss", "heldout_loss", "mean_best8"]].mean()
    out["episodes_per_preference"] = w["train_episodes"].sum() / w["queries"].sum().replace(0, np.nan)
    out["episodes"] = (out.index + 1) * WINDOW * gen["train_episodes"].median()
    return out


def load(setting: str, folders: list[Path]) -> tuple[list[dict], list[pd.DataFrame]]:
    rows, curves = [], []
    for folder in folders:
        for log in find_logs(folder):
            run = load_run(log, tables=("episodes", "models", "preferences", "generations"))
            task, seed = run.metadata["task"], int(run.metadata["seed"])
            gen = per_generation(run)
            final = float(gen["mean_best8"].iloc[-LAST:].mean())
            rows.append(
                {
                    "setting": setting,
                    "task": task,
                    "seed": seed,
                    "final": final,
                    "stuck": final < STUCK[task],
                    "preferences": int(run.tables["preferences"].shape[0]),
                    "wall_s": run.wall_s,
                    "log": str(log),
                }
            )
            c = windows(gen)
            c["setting"], c["task"], c["seed"], c["stuck"] = setting, task, seed, final < STUCK[task]
            curves.append(c.reset_index(names="window"))
            print(f"{setting} {task} seed {seed}: final {final:.4g}", file=sys.stderr)
    return rows, curves


def remedies_table(runs: pd.DataFrame) -> pd.DataFrame:
    out = []
    for (task, setting), r in runs.groupby(["task", "setting"], sort=False):
        base = runs[(runs.task == task) & (runs.setting == "defaults")]
        same = base[base.seed.isin(r.seed)] if setting != "defaults" else base
        out.append(
            {
                "task": task,
                "setting": setting,
                "n": len(r),
                "seeds": f"{r.seed.min()}-{r.seed.max()}",
                "stuck": int(r.stuck.sum()),
                "stuck_fraction": r.stuck.mean(),
                "mean": r.final.mean(),
                "sd": r.final.std(),
                "median": r.final.median(),
                "p_vs_defaults": rank_sum_p(r.final, same.final) if setting != "defaults" else np.nan,
                "preferences_median": r.preferences.median(),
                "wall_s_median": r.wall_s.median(),
            }
        )
    return pd.DataFrame(out)


def mechanism_figure(curves: pd.DataFrame, task: str, path: Path) -> None:
    c = curves[(curves.task == task) & (curves.setting == "defaults")]
    fig, axes = plt.subplots(2, 3, figsize=(13, 7), sharex=True)
    names = {
        "fresh_accuracy": "fresh-pair accuracy",
        "rank_corr": "rank corr. predicted vs true (population)",
        "spread": "sd of true returns (population)",
        "episodes_per_preference": "training episodes per preference",
        "train_loss": "training loss",
        "heldout_loss": "held-out loss (fresh pairs)",
    }
    for ax, metric in zip(axes.flat, METRICS, strict=True):
        for stuck, colour in ((False, "tab:blue"), (True, "tab:red")):
            g = c[c.stuck == stuck].groupby("episodes")[metric]
            n = c[c.stuck == stuck].seed.nunique()
            if n == 0:
                continue
            med, q1, q3 = g.median(), g.quantile(0.25), g.quantile(0.75)
            ax.plot(med.index, med.values, color=colour, label=f"{'stuck' if stuck else 'good'} (n={n})")
            ax.fill_between(med.index, q1.values, q3.values, color=colour, alpha=0.2)
        ax.set_title(names[metric], fontsize=10)
        ax.set_xlabel("training episodes")
    axes.flat[0].legend()
    fig.suptitle(f"{task}: stuck runs (final < {STUCK[task]:g}) against good ones, median and IQR over runs")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--defaults", type=Path, nargs="+", required=True)
    p.add_argument("--remedy", action="append", default=[], help="NAME=FOLDER")
    p.add_argument("-o", "--out", type=Path, required=True)
    args = p.parse_args(argv)
    sets = {"defaults": args.defaults} | {
        name: [Path(f)] for name, f in (r.split("=", 1) for r in args.remedy) if Path(f).exists()
    }
    rows, curves = [], []
    for setting, folders in sets.items():
        folders = [f / t / "return_model" for f in folders for t in STUCK if (f / t / "return_model").exists()]
        r, c = load(setting, folders)
        rows += r
        curves += c
    runs, curves = pd.DataFrame(rows), pd.concat(curves, ignore_index=True)
    args.out.mkdir(parents=True, exist_ok=True)
    runs.drop(columns="log").to_csv(args.out / "runs.csv", index=False, float_format="%.5g")
    curves.to_csv(args.out / "curves.csv", index=False, float_format="%.5g")
    remedies_table(runs).to_csv(args.out / "remedies.csv", index=False, float_format="%.4g")
    for task in runs.task.unique():
        mechanism_figure(curves, task, args.out / f"mechanism_{task}.png")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
