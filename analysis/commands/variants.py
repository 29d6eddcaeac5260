"""`python -m analysis.variants DIR [DIR ...] --keys model.init,model.dropout [--episodes N] -o OUT.csv`:
final mean-of-best-8 per task, condition and the values of any config keys, over seeds.

For a one-factor-at-a-time comparison such as the TCN's start (`+experiment=tcn_start` beside the
paper grid): each run's final return is the mean of its /generation `mean_best8` over the
`--final-generations` generations (`analysis.metrics.final`'s definition; `--last` is the same flag) ending
at `--episodes` training episodes (default: the run's end), so runs of different budgets compare at
the same point. Reads only /generation records (the live-logged
values, which the test suite checks against the ones recomputed from episodes).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from analysis.cli import Parser, UsageError, add_cache_arguments, cache_of, one_line_errors, positive
from analysis.metrics import final as final_def
from analysis.metrics.variants import finals, summarise
from analysis.outputs import partial_file
from analysis.report import markdown
from analysis.tables.load import find_logs


@one_line_errors
def main(argv: list[str] | None = None) -> int:
    p = Parser(prog="python -m analysis.variants", description=__doc__.split("\n\n")[0])
    p.add_argument("dirs", type=Path, nargs="+", help="folders searched for log.mcap files")
    p.add_argument("--keys", required=True, help="comma-separated dotted config keys, e.g. model.init,model.dropout")
    p.add_argument(
        "--episodes",
        type=positive,
        default=None,
        help="compare at this many training episodes (default: each run's end)",
    )
    p.add_argument(
        "--final-generations",
        "--last",
        type=positive,
        default=final_def.GENERATIONS,
        dest="last",
        metavar="N",
        help="generations averaged for a run's final return",
    )
    p.add_argument(
        "-o", "--out", type=Path, required=True, help="CSV of the summary (a .runs.csv beside it holds every run)"
    )
    add_cache_arguments(p)
    args = p.parse_args(argv)
    keys = [k.strip() for k in args.keys.split(",") if k.strip()]
    for d in args.dirs:
        if not find_logs(d):
            raise UsageError(f"{d}: no log.mcap in it or under it")
    try:
        per_run = finals(args.dirs, keys, args.episodes, args.last, cache_of(args))
    except KeyError as err:
        raise UsageError(f"--keys: {err.args[0]!r} is not a key of the runs' configs") from None
    if per_run.empty:
        raise UsageError("no runs found (or none reached --episodes)")
    table = summarise(per_run, keys)
    with partial_file(args.out) as tmp, partial_file(args.out.with_suffix(".runs.csv")) as tmp_runs:
        table.to_csv(tmp, index=False)
        per_run.drop(columns="run").to_csv(tmp_runs, index=False)
    print(markdown.table(table.assign(sd=table["sd"].fillna(np.nan))))
    return 0
