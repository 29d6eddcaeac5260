"""Held-out diagnostics of the return model, and the model's training curves (the report's
"Return model on held-out episodes" and "Model training over time" sections).

The eval episodes are never shown to the model or the teacher; in model conditions the log carries
the model's predicted return for each of them (`/episode.predicted_return`, computed with the model
that selected that generation). From them:

    eval_scatter     the last generation's eval episodes of every run: predicted against true return
    rank_correlation per run and generation, Spearman's rank correlation between predicted and true
                     return over that generation's eval episodes (ties get their mean rank)
    smooth           a per-run rolling mean over N generations, for noisy curves (`--smooth N`)

Logs written before eval episodes got a prediction have NaN there; they contribute nothing.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from analysis import final as finals
from analysis import metrics

IDENT = ["run", "task", "condition", "group", "seed"]


def eval_predictions(episodes: pd.DataFrame) -> pd.DataFrame:
    """Eval episodes with a finite predicted return: IDENT, generation, episode, predicted_return, true_return."""
    ev = episodes[(episodes["role"] == "eval") & np.isfinite(episodes["predicted_return"].to_numpy(dtype=np.float64))]
    return ev[IDENT + ["generation", "episode", "predicted_return", "true_return"]].reset_index(drop=True)


def eval_scatter(episodes: pd.DataFrame) -> pd.DataFrame:
    """The eval predictions of each run's last generation that has them."""
    ev = eval_predictions(episodes)
    if ev.empty:
        return ev
    last = ev.groupby("run", observed=True)["generation"].transform("max")
    return ev[ev["generation"] == last].reset_index(drop=True)


def rank_correlation(episodes: pd.DataFrame, gens: pd.DataFrame) -> pd.DataFrame:
    """IDENT, generation, episodes (training episodes so far, from `gens`), rank_correlation: Spearman's ρ
    of each generation's eval episodes (NaN where either side is constant)."""
    ev = eval_predictions(episodes)
    cols = IDENT + ["generation", "episodes", "rank_correlation"]
    if ev.empty:
        return pd.DataFrame(columns=cols)
    keys = ["run", "generation"]
    g = ev.groupby(keys, observed=True)
    ev = ev.assign(rp=g["predicted_return"].rank(method="average"), rt=g["true_return"].rank(method="average"))
    g = ev.groupby(keys, observed=True)
    ev = ev.assign(dp=ev["rp"] - g["rp"].transform("mean"), dt=ev["rt"] - g["rt"].transform("mean"))
    ev = ev.assign(pt=ev["dp"] * ev["dt"], pp=ev["dp"] ** 2, tt=ev["dt"] ** 2)
    sums = ev.groupby(keys, observed=True)[["pt", "pp", "tt"]].sum()
    with np.errstate(divide="ignore", invalid="ignore"):
        rho = sums["pt"] / np.sqrt(sums["pp"] * sums["tt"])
    rho = rho.where((sums["pp"] > 0) & (sums["tt"] > 0))
    out = ev.groupby(keys, observed=True)[IDENT[1:]].first().assign(rank_correlation=rho).reset_index()
    out = out.merge(gens[["run", "generation", "episodes"]], on=keys, how="left")
    return out[cols]


def smooth(frame: pd.DataFrame, columns: list[str], n: int) -> pd.DataFrame:
    """Each column replaced by its rolling mean over the last n generations of the same run (NaNs skipped;
    n <= 1: unchanged)."""
    if n <= 1 or frame.empty:
        return frame
    frame = frame.sort_values(["run", "generation"]).copy()
    for col in columns:
        if col in frame:
            frame[col] = frame.groupby("run", observed=True)[col].transform(
                lambda s: s.rolling(n, min_periods=1).mean()
            )
    return frame


def compute(
    episodes: pd.DataFrame, gens: pd.DataFrame, smooth_n: int = 1, points: int = 2000
) -> dict[str, pd.DataFrame]:
    """The diagnostics' tables: eval_scatter, rank_correlation (per generation), and the curves
    (mean and IQR over runs against training episodes) of rank correlation, fresh accuracy and loss."""
    rank = rank_correlation(episodes, gens)
    model_gens = gens[gens["loss"].notna() | gens["accuracy"].notna()]
    sm = smooth(model_gens, ["accuracy", "loss"], smooth_n)
    sm_rank = smooth(rank, ["rank_correlation"], smooth_n)
    return {
        "eval_scatter": eval_scatter(episodes),
        "rank_correlation": rank,
        "rank_correlation_curves": metrics.curves(sm_rank, "rank_correlation", points=points)
        if len(rank)
        else _no_curves(),
        "accuracy_curves": metrics.curves(sm, "accuracy", points=points) if len(sm) else _no_curves(),
        "loss_curves": metrics.curves(sm, "loss", points=points) if len(sm) else _no_curves(),
    }


def _no_curves() -> pd.DataFrame:
    return pd.DataFrame(columns=[*metrics.GROUP, "episodes", "mean", "q25", "q75", "runs"])


def scatter_figure(scatter: pd.DataFrame, styles):
    """Predicted against true return of the last generation's eval episodes, a panel per task."""
    from analysis import figures

    tasks = sorted(scatter["task"].unique()) if len(scatter) else ["(no eval predictions)"]
    fig, axes = figures._panels(1, len(tasks))
    for ax, task in zip(axes[0], tasks):
        sub = scatter[scatter["task"] == task] if len(scatter) else scatter
        if sub.empty:
            figures._empty(
                ax, "no eval episodes with a predicted return\n(logs from before they were kept, or no model)"
            )
            continue
        for group in figures.ordered_groups(sub):
            c = sub[sub["group"] == group]
            st = styles[(task, group)]
            ax.scatter(
                c["true_return"],
                c["predicted_return"],
                s=12,
                alpha=0.7,
                color=st.colour,
                label=f"{st.label}: {len(c)} episodes, {figures._runs(c['run'].nunique())}",
            )
        ax.set_title(f"{figures.task_title(task)}: last generation's eval episodes")
        ax.set_xlabel("true return")
        ax.set_ylabel("predicted return")
        ax.grid(alpha=0.3)
        figures._legend_below(ax)
    fig.suptitle("Return model on held-out eval episodes: predicted against true return", fontsize=10)
    fig.tight_layout()
    return fig


def smoothing_note(n: int) -> str:
    """The captions' words for the curves' smoothing."""
    if n <= 1:
        return " Curves: raw, one value per generation."
    return f" Curves: per-run rolling mean over {n} generations (`--smooth {n}`; `--smooth 1` for the raw curves), then mean and IQR over seeds."


def write(
    tables: dict[str, pd.DataFrame],
    styles,
    out: Path,
    formats,
    dpi: int,
    smooth_n: int,
    final_generations: int = finals.GENERATIONS,
) -> list[str]:
    """The figures and CSVs into `out`; returns the report's markdown lines for them."""
    from analysis import figures

    image = "png" if "png" in formats else formats[0]
    smoothed = smoothing_note(smooth_n)
    figures.save(scatter_figure(tables["eval_scatter"], styles), out, "eval_predictions", formats, dpi)
    figures.save(
        figures.lines(
            tables["rank_correlation_curves"],
            styles,
            "rank correlation (Spearman)",
            "Rank correlation on held-out eval episodes over training (mean over seeds, IQR shaded)",
        ),
        out,
        "rank_correlation",
        formats,
        dpi,
    )
    figures.save(
        figures.lines(
            tables["accuracy_curves"],
            styles,
            "fresh preference accuracy",
            "Fresh accuracy over training: the model's accuracy on each generation's new queries, before training on them",
        ),
        out,
        "accuracy_curves",
        formats,
        dpi,
    )
    figures.save(
        figures.lines(
            tables["loss_curves"],
            styles,
            "Bradley-Terry training loss",
            "Training loss over training (each model round's mean)",
        ),
        out,
        "loss_curves",
        formats,
        dpi,
    )
    for name in ("eval_scatter", "rank_correlation", "rank_correlation_curves", "accuracy_curves", "loss_curves"):
        tables[name].to_csv(out / f"{name}.csv", index=False)
    per_run = finals.per_run(tables["rank_correlation"], final_generations, value="rank_correlation")
    final = (
        per_run.groupby(["task", "group"], observed=True)
        .agg(runs=("final", "size"), rank_correlation=("final", "mean"), generations=("final_generations", "max"))
        .reset_index()
    )
    from analysis import markdown

    return [
        "## Return model on held-out episodes",
        "",
        f"![Predicted against true return](eval_predictions.{image})",
        "",
        f"![Rank correlation over training](rank_correlation.{image})",
        "",
        "The eval episodes (8 per generation) are never shown to the model or the teacher. Top: the model's "
        "predicted return against the true return for each run's last generation (`eval_scatter.csv`); the "
        "Bradley-Terry loss sees only differences of returns, so each run's model has its own offset (and a scale "
        "set by the teacher's certainty, not by the task's rewards): the ordering is what can be right. Bottom: "
        "Spearman's rank correlation between the two over each generation's eval episodes (`rank_correlation.csv`; "
        f"curves `rank_correlation_curves.csv`).{smoothed} Table: each run's mean over its last {final_generations} generations "
        "(the window of the final return), then the mean over seeds.",
        "",
        markdown.table(final) if len(final) else "_(no eval episodes with a predicted return)_",
        "",
        "## Model training over time",
        "",
        f"![Fresh accuracy](accuracy_curves.{image})",
        "",
        f"![Training loss](loss_curves.{image})",
        "",
        "Fresh accuracy: each generation's queries predicted by the model before it trains on them (ties left out, "
        "p = 0.5 counts half). Loss: each model round's mean Bradley-Terry loss on its minibatches. Mean over the seeds "
        f"of a group, IQR shaded (`accuracy_curves.csv`, `loss_curves.csv`).{smoothed}",
        "",
    ]
