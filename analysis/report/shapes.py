"""The report's "Rankings and graded preferences" section (tables of `analysis.metrics.shapes`)."""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from analysis.figures import panels
from analysis.figures.settings import curves_figure
from analysis.metrics import final as finals
from analysis.metrics.settings import REACH_SMOOTH
from analysis.metrics.shapes import compute
from analysis.report import markdown


def section(
    ds,
    out: Path,
    gens: pd.DataFrame,
    levels: dict[str, float] | None = None,
    formats: tuple[str, ...] = ("png", "pdf"),
    dpi: int = 150,
    final_generations: int = finals.GENERATIONS,
) -> list[str]:
    """Writes shapes_*.csv and the curves' figures into `out`; returns the report's section (markdown
    lines), [] without rankings or grades."""
    tables = compute(ds, gens, levels, final_generations)
    if tables is None:
        return []
    for name, frame in tables.items():
        frame.to_csv(Path(out) / f"shapes_{name}.csv", index=False)
    for x, label in (
        ("equivalents", "preference-equivalents asked"),
        ("implied_pairs", "implied pairwise comparisons asked"),
    ):
        panels.save(curves_figure(tables[f"curve_{x}"], x, label), out, f"shapes_curves_{x}", formats, dpi)
    image = "png" if "png" in formats else formats[0]
    show = {k: v.round(3) for k, v in tables.items()}
    return [
        "## Rankings and graded preferences",
        "",
        "Per task and query shape (mean over seeds). Effort counted three ways: `preferences` (queries: a pair or a ranking is one), "
        "`equivalents` (a ranking of K counts K - 1, a top-m one m) and `implied_pairs` (the pairwise comparisons a query implies). "
        f"{finals.describe(final_generations)}; eval_kendall: Kendall's tau-b between predicted and true "
        "returns of each generation's held-out eval episodes, mean over the same generations. accuracy: the model's fresh predictions "
        "(before training on them) over the implied pairs of each answer, ties left out; weighted_accuracy: the same weighted by the "
        "pair's grade (section 5.4); accuracy_oracle: against the oracle's answer (for rankings its full ranking); teacher_agreement: "
        "the teacher's answers (a ranking's implied pairs) equal to the oracle's; kendall_given: tau-b between the model's order "
        "and the given one; log_likelihood: of the given ranking (Plackett-Luce, ties as shared stages); ece: expected calibration "
        "error of the implied pairs (20 equal-count bins). Data: `shapes_summary.csv`, per run `shapes_runs.csv`.",
        "",
        markdown.table(show["summary"]),
        "",
        "Against binary pairs: each ranking or graded shape's final against each binary-pairs shape's of the task; effect = "
        "difference of the means (positive: the shape ends higher), a 95 % bootstrap interval over seeds, the exact two-sided "
        "rank-sum p; verdict `yes` when the shape ends higher at p < 0.05, `no` when lower at p < 0.05, otherwise the words "
        "say which way the means point. Data: `shapes_against_pairs.csv`.",
        "",
        markdown.table(show["against_pairs"])
        if len(tables["against_pairs"])
        else "No binary-pairs runs to compare with.",
        "",
        f"Effort needed: the counts when a run's mean-of-best-8, as a rolling mean over {REACH_SMOOTH} generations, first reached "
        "the task's `level`; mean and sd over the runs that reached it (`reached` of `runs`). Data: `shapes_reach.csv`.",
        "",
        markdown.table(show["reach"]),
        "",
        f"![Return against preference-equivalents](shapes_curves_equivalents.{image})",
        "",
        f"![Return against implied pairwise comparisons](shapes_curves_implied_pairs.{image})",
        "",
        "Curves: mean-of-best-8 against the effort so far, mean over runs, interquartile range shaded; data "
        "`shapes_curve_equivalents.csv`, `shapes_curve_implied_pairs.csv`.",
        "",
    ]
