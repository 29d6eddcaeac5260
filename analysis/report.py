"""`python -m analysis.report RUNS_DIR -o OUT_DIR`: Figures 2-4, Table 1 and the metric tables of
every pbrl log under RUNS_DIR, recomputed from the raw records, with a report.md that embeds them.

Written into OUT_DIR:
    figure2.{png,pdf}          mean-of-best-8 return against training episodes
    figure3.{png,pdf}          calibration curves (equal-count bins)
    figure4.{png,pdf}          error rate and training loss per model condition
    preference_rate.{png,pdf}  training episodes per preference over training
    figure2.csv, figure3.csv, figure4.csv, preference_rate.csv   the data drawn
    eval_predictions.{png,pdf}, rank_correlation.{png,pdf}, accuracy_curves.{png,pdf}, loss_curves.{png,pdf}
                               the return model on held-out eval episodes; fresh accuracy and loss over
                               training (analysis.diagnostics; CSVs of the same names)
    generations.csv            every run's recomputed per-generation metrics
    table1.csv                 hyperparameters and parameter counts per task and model
    runs.csv, seeds.csv, bad_logs.csv
    report.md
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass
from pathlib import Path

import pandas as pd
from tqdm.auto import tqdm

from analysis.cli import HelpFormatter
from analysis import diagnostics, feedback, figures, human, markdown, metrics, paper_claims, shapes, tables
from analysis.conditions import styles as condition_styles
from analysis.load import TABLES, Dataset, concat, find_logs, load_dir, warning_lines


@dataclass
class Results:
    """Everything the report shows, as DataFrames (see the module docstring for the files)."""

    generations: pd.DataFrame
    summary: pd.DataFrame
    figure2: pd.DataFrame
    figure3: pd.DataFrame
    figure4: pd.DataFrame
    preference_rate: pd.DataFrame
    preference_rate_curves: pd.DataFrame
    table1: pd.DataFrame
    runs: pd.DataFrame
    seeds: pd.DataFrame
    bad: pd.DataFrame
    claims: pd.DataFrame
    diagnostics: dict = None  # analysis.diagnostics.compute: held-out predictions, accuracy and loss curves
    smooth: int = 1


def compute(ds: Dataset, bins: int = 20, window: int = 50, points: int = 2000, smooth: int = 1) -> Results:
    """All metric tables of a loaded Dataset (curves smoothed by a per-run rolling mean over `smooth` generations)."""
    if "rankings" not in ds.tables:  # /ranking records of runs with query.k > 2 (analysis/shapes.py)
        ds.tables["rankings"] = shapes.load_rankings(ds.runs)
    gens = shapes.with_effort(metrics.per_generation(ds.episodes, ds.preferences, ds.models), ds.tables["rankings"], ds.preferences)
    summary = metrics.run_summary(gens, ds.preferences, ds.models)
    rate = metrics.preference_rate(gens, window)
    calibration = metrics.calibration(ds.preferences, bins)
    return Results(
        generations=gens,
        summary=summary,
        figure2=metrics.curves(diagnostics.smooth(gens, ["mean_best8"], smooth), "mean_best8", points=points),
        figure3=calibration,
        figure4=metrics.model_metrics(ds.preferences, ds.models),
        preference_rate=rate,
        preference_rate_curves=metrics.curves(rate, "rate_window", points=points),
        table1=tables.table1(ds.runs),
        runs=tables.runs_table(ds.runs, summary),
        seeds=tables.seeds_table(ds.runs),
        bad=tables.bad_table(ds.bad, ds.truncated),
        claims=paper_claims.claims(ds.episodes, summary, gens, calibration, paper_claims.table1_rows(ds.runs)),
        diagnostics=diagnostics.compute(ds.episodes, gens, smooth, points),
        smooth=smooth,
    )


def preference_rate_figure(curves: pd.DataFrame, styles, window: int):
    return figures.lines(
        curves, styles, f"training episodes per preference\n(last {window} generations)", "Preference rate over training (mean over runs, IQR shaded)"
    )


def write(ds: Dataset, res: Results, out: Path, formats: tuple[str, ...], window: int, dpi: int, progress: bool,
          levels: dict[str, float] | None = None) -> Path:  # fmt: skip
    """Figures, CSVs and report.md into `out`; returns the report's path."""
    out.mkdir(parents=True, exist_ok=True)
    styles = condition_styles(ds.identity)
    steps = [
        ("figure2", lambda: figures.figure2(res.figure2, styles)),
        ("figure3", lambda: figures.figure3(res.figure3, styles)),
        ("figure4", lambda: figures.figure4(res.figure4, styles)),
        ("preference_rate", lambda: preference_rate_figure(res.preference_rate_curves, styles, window)),
    ]
    for name, draw in tqdm(steps, desc="figures", disable=not progress):
        figures.save(draw(), out, name, formats, dpi)
    csvs = {
        "figure2.csv": res.figure2,
        "figure3.csv": res.figure3,
        "figure4.csv": res.figure4,
        "preference_rate.csv": res.preference_rate_curves,
        "generations.csv": res.generations,
        "runs.csv": res.runs,
        "seeds.csv": res.seeds,
        "bad_logs.csv": res.bad,
        "claims.csv": res.claims,
    }
    for name, frame in csvs.items():
        frame.to_csv(out / name, index=False)
    res.table1.to_csv(out / "table1.csv")
    path = out / "report.md"
    held_out = diagnostics.write(res.diagnostics, styles, out, formats, dpi, res.smooth) if res.diagnostics is not None else []
    sweep = feedback.section(ds, out, formats, dpi, levels, gens=res.generations)  # feedback_*.csv and figures too
    shaped = shapes.section(ds, out, res.generations, levels, formats, dpi)  # shapes_*.csv and figures too
    path.write_text(report_markdown(ds, res, formats, window, [*held_out, *sweep, *shaped, *human.section(ds, out)]))  # human.csv too
    return path


def report_markdown(ds: Dataset, res: Results, formats: tuple[str, ...], window: int, extra: list[str] = ()) -> str:
    image = "png" if "png" in formats else formats[0]
    tasks = ", ".join(markdown.escape(figures.task_title(t)) for t in sorted(ds.identity["task"].unique())) or "none"
    s = res.summary
    rate = (
        s[s["preferences"] > 0]
        .groupby(["task", "condition"])
        .agg(runs=("run", "size"), preferences=("preferences", "sum"), episodes=("episodes", "sum"),
             rate_mean=("preference_rate", "mean"), rate_min=("preference_rate", "min"), rate_max=("preference_rate", "max"))  # fmt: skip
        .reset_index()
    )
    rate.insert(5, "episodes_per_preference", rate["episodes"] / rate["preferences"])
    fig4 = res.figure4.rename(columns={"mean": "mean over records", "q25": "run q25", "q75": "run q75"})
    runs_cols = ["run", "task", "condition", "seed", "status", "generations", "episodes", "preferences",
                 "final_mean_best8", "error_rate", "loss", "preference_rate"]  # fmt: skip
    lines = [
        "# pbrl analysis report",
        "",
        f"Logs under {markdown.code(ds.root)}: {len(ds.runs) + len(ds.bad)} found, {len(ds.runs)} runs loaded "
        f"({len(ds.truncated)} truncated, read up to their last complete chunk), {len(ds.bad)} unreadable and left out. "
        f"Tasks: {tasks}. Every number is recomputed from the logs' raw records.",
        "",
        "## The paper's claims beside ours",
        "",
        f"Each claim of sections 5.1-5.4, footnotes 14-15 and Table 1 with the paper's number or ordering and ours. "
        f"\"Final\": each run's mean-of-best-8 averaged over its last {paper_claims.FINAL_GENERATIONS} generations, "
        "then mean ± sd over its condition's seeds. \"holds\": n/a where the runs it needs are missing. Data: `claims.csv`.",
        "",
        markdown.table(res.claims),
        "",
        "## Figure 2: return over training",
        "",
        f"![Figure 2](figure2.{image})",
        "",
        "Mean-of-best-8 return (mean true return of the eval episodes of the 8 best policies of each generation) "
        "against training episodes so far. Lines: mean over the runs (seeds) of a condition; shaded: interquartile "
        "range between runs. Colour: kernel size K of the model (7 return model, 1 reward model, N/A true return); "
        "dashed: policy without memory. Runs are aligned on the training-episodes axis (linear interpolation; "
        "a run counts only up to its last episode). Data: `figure2.csv`.",
        "",
        "## Figure 3: calibration",
        "",
        f"![Figure 3](figure3.{image})",
        "",
        "Confidence max(p, 1 - p) of each prediction (the model's probability at the moment of asking) against "
        "the fraction of correct predictions, in equal-count bins accumulated over all runs of a condition; "
        "ties are left out, p = 0.5 counts half. Data: `figure3.csv`.",
        "",
        "## Figure 4: error rate and training loss",
        "",
        f"![Figure 4](figure4.{image})",
        "",
        "Bars: mean over all records of a condition (every query for the error rate, every model round for the "
        "loss); narrow bars: interquartile range of the runs' own means. Data: `figure4.csv`.",
        "",
        markdown.table(fig4),
        "",
        "## Preference rate",
        "",
        f"![Preference rate](preference_rate.{image})",
        "",
        f"Training episodes per preference over the last {window} generations (figure; `preference_rate.csv`) and "
        "over whole runs (table: pooled over the runs of a condition, and the mean, min and max of the runs' own rates).",
        "",
        markdown.table(rate),
        "",
        "## Table 1: hyperparameters",
        "",
        "Read from the logs' metadata (`config`, `policy_params`, `model_params`, `receptive_field*`); "
        "\"x (y)\": return model (reward model); values joined by \" / \" where a task's logs disagree. Data: `table1.csv`.",
        "",
        tables.table1_markdown(res.table1, figures.task_title) if len(res.table1.columns) else "_(no runs)_",
        "",
        *extra,  # sections of other modules (analysis/human.py)
        "## Runs",
        "",
        markdown.table(res.runs[[c for c in runs_cols if c in res.runs.columns]]) if len(res.runs) else "_(none)_",
        "",
        "All columns, with paths: `runs.csv`; per generation: `generations.csv`.",
        "",
        "## Seeds",
        "",
        markdown.table(res.seeds),
        "",
        "## Missing or bad logs",
        "",
    ]
    missing = res.seeds[(res.seeds["runs"] == 0) | (res.seeds["missing_seeds"] != "")]
    if len(missing):
        for row in missing.itertuples():
            what = "no runs" if row.runs == 0 else f"seeds {row.missing_seeds} missing"
            lines.append(f"- missing: {markdown.escape(row.task)} / {markdown.escape(row.condition)}: {markdown.escape(what)}")
    for b in ds.bad:
        lines.append(f"- bad (left out): {markdown.escape(b.reason)}")
    for r in ds.truncated:
        lines.append(f"- {'damaged' if r.damaged else 'truncated'} (read in part): {markdown.code(r.path)}: {r.records} records recovered ({markdown.escape(r.error)})")
    for other in ds.others:
        lines.append(f"- not analysed (not named log.mcap): {markdown.code(other)}")
    for r in ds.runs:
        if r.complete and r.status != "complete":
            lines.append(f"- ended {markdown.escape(r.status)}: {markdown.code(r.path)}: " + "; ".join(markdown.escape(f"{k}={v}") for k, v in r.end.items() if k != "status"))
    if lines[-1] == "":
        lines.append("None.")
    return "\n".join(lines) + "\n"


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="python -m analysis.report",
        description="Recompute the paper's metrics from every pbrl log (log.mcap) under RUNS_DIR and write "
        "Figures 2-4, Table 1, CSV tables and report.md into OUT_DIR. Truncated logs are read up to their "
        "last complete chunk; unreadable ones are left out and listed in the report.",
        formatter_class=HelpFormatter,
    )
    p.add_argument("runs_dir", type=Path, help="folder searched recursively for log.mcap files (or one log file)")
    p.add_argument("-o", "--out", type=Path, required=True, metavar="OUT_DIR", help="output folder (created; files in it are overwritten)")
    p.add_argument("--bins", type=int, default=20, help="equal-count calibration bins of Figure 3")
    p.add_argument("--window", type=int, default=50, help="generations per window of the preference rate over time")
    p.add_argument("--points", type=int, default=2000, help="at most about this many x values per curve of Figure 2")
    p.add_argument("--formats", default="png,pdf", help="comma-separated figure formats (matplotlib savefig)")
    p.add_argument("--dpi", type=int, default=150, help="resolution of raster figures")
    p.add_argument("--level", action="append", default=[], metavar="TASK=RETURN", help="feedback section: per task, the return level for the table of preferences needed to reach it (default: the 25th percentile of the task's final returns)")
    p.add_argument("--smooth", type=int, default=1, metavar="N", help="curves: rolling mean over N generations per run (1: none)")
    p.add_argument("--exclude-truncated", action="store_true", help="leave truncated logs out of figures and tables (still listed)")
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    return p


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    formats = tuple(f.strip() for f in args.formats.split(",") if f.strip())
    progress = not args.no_progress and sys.stderr.isatty()  # bars redraw; into a file they only clutter it
    if not find_logs(args.runs_dir):
        print(f"no {args.runs_dir / 'log.mcap'} nor any log.mcap under {args.runs_dir}", file=sys.stderr)
    with warning_lines():
        ds = load_dir(args.runs_dir, progress=progress)
    if args.exclude_truncated and ds.truncated:
        keep = [r for r in ds.runs if r.complete]
        ds = Dataset(ds.root, keep, ds.bad, ds.truncated, ds.others, {})
        ds.tables = {name: concat(keep, name) for name in TABLES}
    res = compute(ds, args.bins, args.window, args.points, args.smooth)
    levels = {task: float(value) for task, value in (item.split("=", 1) for item in args.level)}
    path = write(ds, res, args.out, formats, args.window, args.dpi, progress, levels)
    print(f"{len(ds.runs)} runs ({len(ds.truncated)} truncated), {len(ds.bad)} bad logs -> {path.resolve()}")
    for b in ds.bad:
        print(f"bad log: {b.reason}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
