"""The report's files: figures, CSVs and report.md, into the report's staging folder."""

from __future__ import annotations

from pathlib import Path

import pandas as pd
from tqdm.auto import tqdm

from analysis.figures import paper as figures
from analysis.figures.cache import Figures
from analysis.figures.styles import styles as condition_styles
from analysis.report import heldout, human, settings, shapes
from analysis.report.document import report_markdown
from analysis.report.results import Results
from analysis.tables.dataset import Dataset


def preference_rate_figure(curves: pd.DataFrame, styles, window: int):
    return figures.lines(
        curves,
        styles,
        f"training episodes per preference\n(last {window} generations)",
        "Preference rate over training (mean over seeds, IQR shaded)",
    )


def figure_formats(formats: tuple[str, ...], pdf: bool) -> tuple[str, ...]:
    """The formats to write: `formats`, and PDF too when asked for (`--pdf`)."""
    return tuple(dict.fromkeys([*formats, *(["pdf"] if pdf else [])]))


def write(
    ds: Dataset,
    res: Results,
    out: Path,
    formats: tuple[str, ...] = ("png",),
    window: int = 50,
    dpi: int = 150,
    progress: bool = False,
    levels: dict[str, float] | None = None,
    *,
    pdf: bool = False,
    previous: Path | None = None,
) -> Path:
    """Figures, CSVs and report.md into the folder `out` (the report's staging folder); returns the report's path.
    Figures are PNG unless `formats` says otherwise, PDF too with `pdf`; a figure whose data and code are
    those of an intact file of `previous` (default: the result the staging folder replaces) is not redrawn
    (`analysis.figures.cache`)."""
    out.mkdir(parents=True, exist_ok=True)
    formats = figure_formats(tuple(formats), pdf)
    saver = Figures(out, formats, dpi, previous, code=[__file__, heldout.__file__])
    styles = condition_styles(ds.identity)
    smoothed = f"\nper-run rolling mean over {res.smooth} generations" if res.smooth > 1 else ""
    steps = [
        ("figure2", lambda: figures.figure2(res.figure2, styles, note=smoothed), (res.figure2, smoothed)),
        ("figure3", lambda: figures.figure3(res.figure3, styles), (res.figure3,)),
        ("figure4", lambda: figures.figure4(res.figure4, styles), (res.figure4,)),
        (
            "preference_rate",
            lambda: preference_rate_figure(res.preference_rate_curves, styles, window),
            (res.preference_rate_curves, window),
        ),
    ]
    for name, draw, data in tqdm(steps, desc="figures", disable=not progress):
        saver.save(name, draw, styles, *data)
    csvs = {
        "figure2.csv": res.figure2,
        "figure3.csv": res.figure3,
        "figure4.csv": res.figure4,
        "preference_rate.csv": res.preference_rate_curves,
        "generations.csv": res.generations,
        "achieved.csv": res.achieved,
        "runs.csv": res.runs,
        "seeds.csv": res.seeds,
        "bad_logs.csv": res.bad,
    }
    if res.claims is not None:
        csvs["claims.csv"] = res.claims
    for name, frame in csvs.items():
        frame.to_csv(out / name, index=False)
    res.table1.to_csv(out / "table1.csv")
    path = out / "report.md"
    held_out = (
        heldout.write(res.diagnostics, styles, out, formats, dpi, res.smooth, res.final_generations, saver)
        if res.diagnostics is not None
        else []
    )
    sweep = settings.section(
        ds,
        out,
        formats,
        dpi,
        levels,
        gens=res.generations,
        final_generations=res.final_generations,
        smooth_n=res.smooth,
    )
    shaped = shapes.section(
        ds, out, res.generations, levels, formats, dpi, res.final_generations
    )  # shapes_*.csv and figures too
    path.write_text(
        report_markdown(ds, res, formats, window, [*held_out, *sweep, *shaped, *human.section(ds, out)])
    )  # human.csv too
    return path
