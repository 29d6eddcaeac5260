"""The `python -m analysis.report` command line (see `analysis.report`)."""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

from analysis.cli import (
    HelpFormatter,
    Parser,
    UsageError,
    add_cache_arguments,
    cache_of,
    one_line_errors,
    positive,
)
from analysis.metrics import final as finals
from analysis.metrics import inventory
from analysis.outputs import OutputFolder
from analysis.report import provenance, readme
from analysis.report.results import AUTO_SMOOTH_ABOVE, compute
from analysis.report.write import write
from analysis.tables.dataset import Dataset, concat, group_runs, load_dir
from analysis.tables.load import TABLES, find_logs, warning_lines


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
        "--formats", type=_formats, default="png", help="comma-separated figure formats (matplotlib savefig)"
    )
    p.add_argument("--pdf", action="store_true", help="also write every figure as PDF")
    p.add_argument(
        "--readme", type=Path, help="a results README whose generated sections are rewritten from this report's CSVs"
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
    p.add_argument(
        "--verify",
        action="store_true",
        help="re-read every log even where its cache is valid, and name any cache that differs from its log",
    )
    add_cache_arguments(p)
    return p


def _append(report: Path, lines: list[str]) -> None:
    if lines:
        with open(report, "a", encoding="utf-8") as f:
            f.write("\n".join(lines) + "\n")


@one_line_errors
def main(argv: list[str] | None = None) -> int:
    started = time.time()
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
            ds.tables = {**{name: concat(keep, name) for name in TABLES}, "labels": ds.labels}
        res = compute(ds, args.bins, args.window, args.points, args.smooth, args.final_generations)
        write(ds, res, stage, args.formats, args.window, args.dpi, progress, dict(args.level), pdf=args.pdf)
        provenance.write(stage, ds.runs, args.runs_dir, started, expected=provenance.expected_for(ds.runs))
        _append(stage / "report.md", inventory.unanswered_lines(ds.runs, ds.root))
        folder.commit()
    if args.readme:
        readme.regenerate(args.readme, args.out)
    path = args.out / "report.md"
    print(f"{len(ds.runs)} runs ({len(ds.truncated)} truncated), {len(ds.bad)} bad logs -> {path.resolve()}")
    for b in ds.bad:
        print(f"bad log: {b.reason}", file=sys.stderr)
    return 0
