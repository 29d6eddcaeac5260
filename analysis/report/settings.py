"""The report's "Settings compared" section (tables of `analysis.metrics.settings`)."""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from analysis.figures import panels
from analysis.figures.settings import curves_figure, final_figure
from analysis.metrics import final as finals
from analysis.metrics.settings import REACH_SMOOTH, compute
from analysis.report import markdown
from analysis.report.heldout import smoothing_note


def section(
    ds,
    out: Path,
    formats: tuple[str, ...] = ("png", "pdf"),
    dpi: int = 150,
    levels: dict[str, float] | None = None,
    gens: pd.DataFrame | None = None,
    final_generations: int = finals.GENERATIONS,
    smooth_n: int = 1,
) -> list[str]:
    """Writes feedback_*.csv and figures into `out`; returns the report's section (markdown lines), [] without a sweep."""
    tables = compute(ds, levels, gens, final_generations, smooth_n)
    if tables is None:
        return []
    out = Path(out)
    for name, frame in tables.items():
        frame.to_csv(out / f"feedback_{name}.csv", index=False)
    definition = finals.describe(final_generations)
    panels.save(final_figure(tables["final"], tables["per_run"], definition), out, "feedback_final", formats, dpi)
    panels.save(
        curves_figure(tables["curve_preferences"], "preferences", "preferences asked"),
        out,
        "feedback_curves_preferences",
        formats,
        dpi,
    )
    panels.save(
        curves_figure(tables["curve_episodes"], "episodes", "training episodes"),
        out,
        "feedback_curves_episodes",
        formats,
        dpi,
    )
    image = "png" if "png" in formats else formats[0]
    final = tables["final"].copy()
    for c in final.columns:
        if final[c].dtype.kind == "f":
            final[c] = final[c].round(3)
    reach = tables["reach"].round(3)
    return [
        "## Settings compared (teacher, query, schedule, any key)",
        "",
        "The groups of each task where a condition was run with several settings: runs are told apart by every config key "
        "that differs between them except the seed (the label names the keys that differ within a condition). "
        f"{definition[0].upper() + definition[1:]}; mean, sd, q25 and q75 over seeds. "
        "accuracy_given / accuracy_oracle: the model's fresh predictions (P(first) when asked) against the teacher's labels "
        "and against the oracle's (ties left out, p = 0.5 counts half); teacher_agreement: the teacher's answers equal to "
        "the oracle's (skips left out); skip_rate: pairs the teacher did not answer. Data: `feedback_final.csv`, per run `feedback_per_run.csv`.",
        "",
        f"![Final return per setting](feedback_final.{image})",
        "",
        markdown.table(final),
        "",
        f"Preferences needed: the preferences asked when a run's mean-of-best-8, as a rolling mean over {REACH_SMOOTH} generations, "
        "first reached the task's `level` (default: the 25th percentile of all its runs' final returns); mean and sd over the "
        "runs that reached it (`reached` of `runs`). Data: `feedback_reach.csv`.",
        "",
        markdown.table(reach),
        "",
        f"![Return against preferences asked](feedback_curves_preferences.{image})",
        "",
        f"![Return against training episodes](feedback_curves_episodes.{image})",
        "",
        "Curves: mean over seeds, interquartile range shaded; data `feedback_curve_preferences.csv`, `feedback_curve_episodes.csv`."
        + smoothing_note(smooth_n),
        "",
    ]
