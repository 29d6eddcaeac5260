"""The report's "Return model on held-out episodes" and "Model training over time" sections
(tables of `analysis.metrics.heldout`)."""

from __future__ import annotations

from functools import partial
from pathlib import Path

import pandas as pd

from analysis.figures import paper as figures
from analysis.figures.cache import Figures
from analysis.figures.predictions import centred_scatter_figure
from analysis.metrics import final as finals
from analysis.report import markdown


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
    saver: Figures | None = None,
) -> list[str]:
    """The figures and CSVs into `out`; returns the report's markdown lines for them. `saver`: the report's
    figure cache (default: one for `out`, this module's code in its key)."""
    image = "png" if "png" in formats else formats[0]
    smoothed = smoothing_note(smooth_n)
    _figures(tables, styles, saver or Figures(out, formats, dpi, code=[__file__]))
    for name in ("eval_scatter", "rank_correlation", "rank_correlation_curves", "accuracy_curves", "loss_curves"):
        tables[name].to_csv(out / f"{name}.csv", index=False)
    per_run = finals.per_run(tables["rank_correlation"], final_generations, value="rank_correlation")
    final = (
        per_run.groupby(["task", "group"], observed=True)
        .agg(runs=("final", "size"), rank_correlation=("final", "mean"), generations=("final_generations", "max"))
        .reset_index()
    )
    return [
        "## Return model on held-out episodes",
        "",
        f"![Predicted against true return](eval_predictions.{image})",
        "",
        f"![Rank correlation over training](rank_correlation.{image})",
        "",
        "The eval episodes (8 per generation) are never shown to the model or the teacher. Top: the model's "
        "predicted return against the true return for each run's last generation (`eval_scatter.csv`), each "
        "run's values minus that run's own means (each run's model has its own offset); the "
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


CURVES = {  # figure: (table, y label, title)
    "rank_correlation": (
        "rank_correlation_curves",
        "rank correlation (Spearman)",
        "Rank correlation on held-out eval episodes over training (mean over seeds, IQR shaded)",
    ),
    "accuracy_curves": (
        "accuracy_curves",
        "fresh preference accuracy",
        "Fresh accuracy over training: the model's accuracy on each generation's new queries, before training on them",
    ),
    "loss_curves": (
        "loss_curves",
        "Bradley-Terry training loss",
        "Training loss over training (each model round's mean)",
    ),
}


def _figures(tables: dict[str, pd.DataFrame], styles, saver: Figures) -> None:
    """eval_predictions, rank_correlation, accuracy_curves and loss_curves, in the saver's formats."""
    scatter = tables["eval_scatter"]
    saver.save("eval_predictions", lambda: centred_scatter_figure(scatter, styles), styles, scatter)
    for name, (table, ylabel, title) in CURVES.items():
        curves = tables[table]
        saver.save(name, partial(figures.lines, curves, styles, ylabel, title), styles, curves, ylabel, title)
