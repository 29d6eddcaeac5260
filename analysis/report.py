"""`python -m analysis.report RUNS_DIR -o OUT_DIR`: Figures 2-4, Table 1 and the metric tables of
every pbrl log under RUNS_DIR, recomputed from the raw records, with a report.md that embeds them.

Runs are pooled only over seeds: every setting that differs between runs makes its own group
(`analysis.groups`), with its own line and row. Every "final" is `analysis.final`'s
(`--final-generations`). The report opens with what the runs achieved; the paper's claims follow
when the folder holds the runs they need (`analysis.paper_claims.missing`), else one line says
which are missing.

Written into OUT_DIR (complete or absent: staged, then moved into place, `complete.json` last;
`analysis.outputs`):
    figure2.{png,pdf}          mean-of-best-8 return against training episodes
    figure3.{png,pdf}          calibration curves (equal-count bins)
    figure4.{png,pdf}          error rate and training loss per model group
    preference_rate.{png,pdf}  training episodes per preference over training
    figure2.csv, figure3.csv, figure4.csv, preference_rate.csv   the data drawn
    eval_predictions.{png,pdf}, rank_correlation.{png,pdf}, accuracy_curves.{png,pdf}, loss_curves.{png,pdf}
                               the return model on held-out eval episodes; fresh accuracy and loss over
                               training (analysis.diagnostics; CSVs of the same names)
    generations.csv            every run's recomputed per-generation metrics
    table1.csv                 hyperparameters and parameter counts per task and model
    achieved.csv, runs.csv, seeds.csv, bad_logs.csv, claims.csv (when the claims are shown)
    report.md
"""

from __future__ import annotations

import argparse
import math
import sys
from dataclasses import dataclass
from pathlib import Path

import pandas as pd
from tqdm.auto import tqdm

from analysis import diagnostics, feedback, figures, human, markdown, metrics, paper_claims, shapes, tables
from analysis import final as finals
from analysis.cli import HelpFormatter, Parser, UsageError, add_cache_arguments, cache_of, one_line_errors, positive
from analysis.conditions import ordered_groups
from analysis.conditions import styles as condition_styles
from analysis.load import TABLES, Dataset, concat, find_logs, group_runs, load_dir, warning_lines
from analysis.outputs import OutputFolder

AUTO_SMOOTH_ABOVE = 300  # runs longer than this many generations are drawn smoothed by default


@dataclass
class Results:
    """Everything the report shows, as DataFrames (see the module docstring for the files)."""

    generations: pd.DataFrame
    summary: pd.DataFrame
    achieved: pd.DataFrame
    figure2: pd.DataFrame
    figure3: pd.DataFrame
    figure4: pd.DataFrame
    preference_rate: pd.DataFrame
    preference_rate_curves: pd.DataFrame
    table1: pd.DataFrame
    runs: pd.DataFrame
    seeds: pd.DataFrame
    bad: pd.DataFrame
    claims: pd.DataFrame | None  # None when the folder lacks runs the claims need (claims_missing says which)
    claims_missing: list[str]
    diagnostics: dict = None  # analysis.diagnostics.compute: held-out predictions, accuracy and loss curves
    smooth: int = 1
    final_generations: int = finals.GENERATIONS


def auto_smooth(gens: pd.DataFrame) -> int:
    """The default smoothing: for runs of more than AUTO_SMOOTH_ABOVE generations, a rolling mean over
    1 % of the longest run's generations (32 for 3,125); 1 (raw) otherwise."""
    longest = int(gens.groupby("run")["generation"].nunique().max()) if len(gens) else 0
    return math.ceil(longest / 100) if longest > AUTO_SMOOTH_ABOVE else 1


def achieved(summary: pd.DataFrame, runs: pd.DataFrame) -> pd.DataFrame:
    """Per task and group: what its runs achieved (final over seeds, preferences, accuracy, wall time)."""
    rows = []
    s = (
        summary.merge(runs[["run", "status", "wall_s"]], on="run", how="left")
        if len(runs)
        else summary.assign(status=[], wall_s=[])
    )
    for task, t in s.groupby("task", sort=True):
        for group in ordered_groups(t):
            g = t[t["group"] == group]
            f = finals.over_seeds(g.groupby("seed")["final_mean_best8"].mean())
            statuses = g["status"].value_counts()
            rows.append(
                {
                    "task": task,
                    "group": group,
                    "runs": len(g),
                    "seeds": ", ".join(map(str, sorted(set(g["seed"])))),
                    "status": ", ".join(f"{n} {k}" for k, n in statuses.items()),
                    "final_mean": f["final_mean"],
                    "final_sd": f["final_sd"],
                    "generations": int(g["generations"].max()),
                    "preferences": g["preferences"].mean(),
                    "accuracy": g["accuracy"].mean(),
                    "wall_s": g["wall_s"].mean(),
                }
            )
    cols = [
        "task",
        "group",
        "runs",
        "seeds",
        "status",
        "final_mean",
        "final_sd",
        "generations",
        "preferences",
        "accuracy",
        "wall_s",
    ]
    return pd.DataFrame(rows, columns=cols)


def compute(
    ds: Dataset,
    bins: int = 20,
    window: int = 50,
    points: int = 2000,
    smooth: int | None = 1,
    final_generations: int = finals.GENERATIONS,
) -> Results:
    """All metric tables of a loaded Dataset (curves smoothed by a per-run rolling mean over `smooth`
    generations; None: `auto_smooth`)."""
    if "rankings" not in ds.tables:  # /ranking records of runs with query.k > 2 (analysis/shapes.py)
        ds.tables["rankings"] = shapes.load_rankings(ds.runs)
    gens = shapes.with_effort(
        metrics.per_generation(ds.episodes, ds.preferences, ds.models), ds.tables["rankings"], ds.preferences
    )
    smooth = auto_smooth(gens) if smooth is None else smooth
    summary = metrics.run_summary(gens, ds.preferences, ds.models, final_generations)
    rate = metrics.preference_rate(gens, window)
    calibration = metrics.calibration(ds.preferences, bins)
    runs = tables.runs_table(ds.runs, summary, ds.root)
    missing = paper_claims.missing(ds.identity)
    claims = (
        None
        if missing
        else paper_claims.claims(
            ds.episodes, summary, gens, calibration, paper_claims.table1_rows(ds.runs), final_generations
        )
    )
    return Results(
        generations=gens,
        summary=summary,
        achieved=achieved(summary, runs),
        figure2=metrics.curves(diagnostics.smooth(gens, ["mean_best8"], smooth), "mean_best8", points=points),
        figure3=calibration,
        figure4=metrics.model_metrics(ds.preferences, ds.models),
        preference_rate=rate,
        preference_rate_curves=metrics.curves(
            diagnostics.smooth(rate, ["rate_window"], smooth), "rate_window", points=points
        ),
        table1=tables.table1(ds.runs),
        runs=runs,
        seeds=tables.seeds_table(ds.runs),
        bad=tables.bad_table(ds.bad, ds.truncated, ds.root),
        claims=claims,
        claims_missing=missing,
        diagnostics=diagnostics.compute(ds.episodes, gens, smooth, points),
        smooth=smooth,
        final_generations=final_generations,
    )


def preference_rate_figure(curves: pd.DataFrame, styles, window: int):
    return figures.lines(
        curves,
        styles,
        f"training episodes per preference\n(last {window} generations)",
        "Preference rate over training (mean over seeds, IQR shaded)",
    )


def write(
    ds: Dataset,
    res: Results,
    out: Path,
    formats: tuple[str, ...],
    window: int,
    dpi: int,
    progress: bool,
    levels: dict[str, float] | None = None,
) -> Path:
    """Figures, CSVs and report.md into the folder `out` (the report's staging folder); returns the report's path."""
    out.mkdir(parents=True, exist_ok=True)
    styles = condition_styles(ds.identity)
    smoothed = f"\nper-run rolling mean over {res.smooth} generations" if res.smooth > 1 else ""
    steps = [
        ("figure2", lambda: figures.figure2(res.figure2, styles, note=smoothed)),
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
        diagnostics.write(res.diagnostics, styles, out, formats, dpi, res.smooth, res.final_generations)
        if res.diagnostics is not None
        else []
    )
    sweep = feedback.section(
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


def report_markdown(ds: Dataset, res: Results, formats: tuple[str, ...], window: int, extra: list[str] = ()) -> str:
    image = "png" if "png" in formats else formats[0]
    tasks = ", ".join(markdown.escape(figures.task_title(t)) for t in sorted(ds.identity["task"].unique())) or "none"
    definition = finals.describe(res.final_generations)
    smoothed = diagnostics.smoothing_note(res.smooth)
    s = res.summary
    rate = (
        s[s["preferences"] > 0]
        .groupby(["task", "group"])
        .agg(
            runs=("run", "size"),
            preferences=("preferences", "sum"),
            episodes=("episodes", "sum"),
            rate_mean=("preference_rate", "mean"),
            rate_min=("preference_rate", "min"),
            rate_max=("preference_rate", "max"),
        )
        .reset_index()
    )
    rate.insert(5, "episodes_per_preference", rate["episodes"] / rate["preferences"])
    fig4 = res.figure4.drop(columns="condition").rename(
        columns={"mean": "mean over records", "q25": "seed q25", "q75": "seed q75", "runs": "seeds"}
    )
    runs_cols = [
        "run",
        "task",
        "group",
        "seed",
        "status",
        "generations",
        "episodes",
        "preferences",
        "final_mean_best8",
        "error_rate",
        "loss",
        "preference_rate",
        "wall_s",
    ]
    if res.claims is not None:
        claims = [
            f"Each claim of sections 5.1-5.4, footnotes 14-15 and Table 1 with the paper's number or ordering and ours. "
            f'"Final": {definition}, then mean ± sd over its condition\'s seeds. Data: `claims.csv`.',
            "",
            markdown.table(res.claims),
        ]
    else:
        claims = [
            "Not shown: the claims compare both tasks' four conditions (copy_memory and pendulum_xy; true_return, return_model, "
            "reward_model, no_memory), each one setting run over seeds. Missing here: "
            + "; ".join(markdown.escape(m) for m in res.claims_missing)
            + "."
        ]
    lines = [
        "# pbrl analysis report",
        "",
        f"Logs under {markdown.code(ds.root)}: {len(ds.runs) + len(ds.bad)} found, {len(ds.runs)} runs loaded "
        f"({len(ds.truncated)} truncated or damaged, read up to their last complete chunk), {len(ds.bad)} unreadable or altered and left out. "
        f"Tasks: {tasks}. Every number is recomputed from the logs' raw records; runs are pooled only over seeds "
        "(every other setting that differs between runs makes its own group, named by the keys that differ).",
        "",
        "## What the runs achieved",
        "",
        f"Per task and group: {definition}; final_mean and final_sd over its seeds (sd needs two); preferences: asked per run "
        "(mean); accuracy: the model's fresh predictions over all of a run's queries (mean over runs); wall_s: seconds from a "
        "run's first to its last record (mean). Data: `achieved.csv`, per run `runs.csv`.",
        "",
        markdown.table(res.achieved),
        "",
        "## The paper's claims beside ours",
        "",
        *claims,
        "",
        "## Figure 2: return over training",
        "",
        f"![Figure 2](figure2.{image})",
        "",
        "Mean-of-best-8 return (mean true return of the eval episodes of the 8 best policies of each generation) "
        "against training episodes so far. Lines: mean over the seeds of a group; shaded: interquartile "
        "range between seeds. Colour: kernel size K of the model (7 return model, 1 reward model, N/A true return; a "
        "condition's further groups take other colours); dashed: policy without memory. Runs are aligned on the "
        f"training-episodes axis (linear interpolation; a run counts only up to its last episode).{smoothed} Data: `figure2.csv`.",
        "",
        "## Figure 3: calibration",
        "",
        f"![Figure 3](figure3.{image})",
        "",
        "Confidence max(p, 1 - p) of each prediction (the model's probability at the moment of asking) against "
        "the fraction of correct predictions, in equal-count bins accumulated over all runs of a group; "
        "ties are left out, p = 0.5 counts half. Data: `figure3.csv`.",
        "",
        "## Figure 4: error rate and training loss",
        "",
        f"![Figure 4](figure4.{image})",
        "",
        "Bars: mean over all records of a group (every query for the error rate, every model round for the "
        "loss); narrow bars: interquartile range of the seeds' own means. Data: `figure4.csv`.",
        "",
        markdown.table(fig4),
        "",
        "## Preference rate",
        "",
        f"![Preference rate](preference_rate.{image})",
        "",
        f"Training episodes per preference over the last {window} generations (figure; `preference_rate.csv`) and "
        f"over whole runs (table: pooled over the runs of a group, and the mean, min and max of the runs' own rates).{smoothed}",
        "",
        markdown.table(rate),
        "",
        "## Table 1: hyperparameters",
        "",
        "Read from the logs' metadata (`config`, `policy_params`, `model_params`, `receptive_field*`); "
        '"x (y)": return model (reward model); values joined by " / " where a task\'s logs disagree. Data: `table1.csv`.',
        "",
        tables.table1_markdown(res.table1, figures.task_title) if len(res.table1.columns) else "_(no runs)_",
        "",
        *extra,  # sections of other modules (analysis/human.py)
        "## Runs",
        "",
        markdown.table(res.runs[[c for c in runs_cols if c in res.runs.columns]]) if len(res.runs) else "_(none)_",
        "",
        f"final_mean_best8: {definition}. All columns, with paths: `runs.csv`; per generation: `generations.csv`.",
        "",
        "## Seeds",
        "",
        markdown.table(res.seeds),
        "",
        "## Missing or bad logs",
        "",
    ]
    where = lambda path: markdown.code(tables.relative(path, ds.root))
    missing = res.seeds[res.seeds["missing_seeds"] != ""]
    for row in missing.itertuples():
        lines.append(
            f"- missing: {markdown.escape(row.task)} / {markdown.escape(row.group)}: seeds {markdown.escape(row.missing_seeds)} missing"
        )
    for b in ds.bad:
        lines.append(f"- bad (left out): {where(b.path)}: {markdown.escape(b.reason.replace(str(b.path) + ': ', ''))}")
    for r in ds.truncated:
        lines.append(
            f"- {'damaged' if r.damaged else 'truncated'} (read in part): {where(r.path)}: {r.records} records recovered ({markdown.escape(r.error)})"
        )
    for other in ds.others:
        lines.append(f"- not analysed (not named log.mcap): {where(other)}")
    for r in ds.runs:
        if r.complete and r.status != "complete":
            lines.append(
                f"- ended {markdown.escape(r.status)}: {where(r.path)}: "
                + "; ".join(markdown.escape(f"{k}={v}") for k, v in r.end.items() if k != "status")
            )
    if lines[-1] == "":
        lines.append("None.")
    return "\n".join(lines) + "\n"


def _formats(text: str) -> tuple[str, ...]:
    """--formats: comma-separated formats matplotlib can write (argparse type)."""
    from matplotlib.backend_bases import FigureCanvasBase

    formats = tuple(dict.fromkeys(f.strip().lower() for f in text.split(",") if f.strip()))
    known = FigureCanvasBase.get_supported_filetypes()
    bad = [f for f in formats if f not in known]
    if not formats or bad:
        raise argparse.ArgumentTypeError(
            f"{', '.join(bad) or 'none given'}: not a figure format; matplotlib writes {', '.join(sorted(known))}"
        )
    return formats


def _level(text: str) -> tuple[str, float]:
    """--level TASK=RETURN (argparse type)."""
    task, sep, value = text.partition("=")
    try:
        number = float(value)
    except ValueError:
        number = math.nan
    if not sep or not task or not math.isfinite(number):
        raise argparse.ArgumentTypeError(f"{text!r}: give TASK=RETURN with a finite number, e.g. copy_memory=-1.5")
    return task, number


def _smooth(text: str):
    """--smooth: auto or N >= 1 (argparse type); auto is None."""
    return None if text == "auto" else positive(text)


def parser() -> argparse.ArgumentParser:
    p = Parser(
        prog="python -m analysis.report",
        description="Recompute the paper's metrics from every pbrl log (log.mcap) under RUNS_DIR and write "
        "Figures 2-4, Table 1, CSV tables and report.md into OUT_DIR. Truncated logs are read up to their "
        "last complete chunk; unreadable or altered ones are left out and listed in the report.",
        formatter_class=HelpFormatter,
    )
    p.add_argument("runs_dir", type=Path, help="folder searched recursively for log.mcap files (or one log file)")
    p.add_argument(
        "-o",
        "--out",
        type=Path,
        required=True,
        metavar="OUT_DIR",
        help="output folder (created; the previous report's files in it are replaced once the new one is complete)",
    )
    p.add_argument("--bins", type=positive, default=20, help="equal-count calibration bins of Figure 3")
    p.add_argument(
        "--window", type=positive, default=50, help="generations per window of the preference rate over time"
    )
    p.add_argument(
        "--points", type=positive, default=2000, help="at most about this many x values per curve of Figure 2"
    )
    p.add_argument(
        "--formats", type=_formats, default="png,pdf", help="comma-separated figure formats (matplotlib savefig)"
    )
    p.add_argument("--dpi", type=positive, default=150, help="resolution of raster figures")
    p.add_argument(
        "--level",
        type=_level,
        action="append",
        default=[],
        metavar="TASK=RETURN",
        help="settings section: per task, the return level for the table of preferences needed to reach it (default: the 25th percentile of the task's final returns)",
    )
    p.add_argument(
        "--smooth",
        type=_smooth,
        default="auto",
        metavar="N",
        help=f"curves: rolling mean over N generations per run (1: the raw curves; auto: 1 percent of the longest run's generations when it has more than {AUTO_SMOOTH_ABOVE}, else 1)",
    )
    finals.add_argument(p, positive)
    p.add_argument(
        "--exclude-truncated", action="store_true", help="leave truncated logs out of figures and tables (still listed)"
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    add_cache_arguments(p)
    return p


@one_line_errors
def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    progress = not args.no_progress and sys.stderr.isatty()  # bars redraw; into a file they only clutter it
    logs = find_logs(args.runs_dir)
    if not logs:
        raise UsageError(f"{args.runs_dir}: no log.mcap in it or under it")
    folder = OutputFolder(args.out, "analysis.report", main="report.md")
    with folder as stage:  # -o is made (and found writable) before any log is read
        with warning_lines():
            ds = load_dir(args.runs_dir, progress=progress, cache=cache_of(args))
        if not ds.runs:
            first = ds.bad[0].reason if ds.bad else "no runs"
            raise UsageError(
                first
                if len(logs) == 1
                else f"{args.runs_dir}: none of its {len(logs)} log.mcap files is a readable pbrl log (first: {first})"
            )
        if args.exclude_truncated and ds.truncated:
            keep = [r for r in ds.runs if r.complete]
            group_runs(keep)
            ds = Dataset(ds.root, keep, ds.bad, ds.truncated, ds.others, {})
            ds.tables = {name: concat(keep, name) for name in TABLES}
        res = compute(ds, args.bins, args.window, args.points, args.smooth, args.final_generations)
        write(ds, res, stage, args.formats, args.window, args.dpi, progress, dict(args.level))
        folder.commit()
    path = args.out / "report.md"
    print(f"{len(ds.runs)} runs ({len(ds.truncated)} truncated), {len(ds.bad)} bad logs -> {path.resolve()}")
    for b in ds.bad:
        print(f"bad log: {b.reason}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
