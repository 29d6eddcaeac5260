"""The report's "Human labels" section (tables of `analysis.metrics.human`)."""

from __future__ import annotations

from pathlib import Path

from analysis.metrics.human import agreement, answers
from analysis.report import markdown


def section(ds, out: Path) -> list[str]:
    """Writes human.csv into `out`; returns the report's "Human labels" section (markdown lines)."""
    table = agreement(answers(ds))
    table.to_csv(Path(out) / "human.csv", index=False)
    if table.empty:
        return []
    return [
        "## Human labels",
        "",
        "Answers given by people: `live` in runs with `teacher=human`, `offline` in labels files of `analysis.label`. "
        "human_oracle: fraction of answers (skips left out) equal to the oracle's label from the true returns; "
        "human_model: agreement with the source model's P(first) when asked (skips, ties and pairs without a model "
        "left out; p = 0.5 counts half); labeler `all`: every labeler of that task and origin. Data: `human.csv`.",
        "",
        markdown.table(table),
        "",
    ]
