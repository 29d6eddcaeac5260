"""`python -m benchmarks.speed`: run the measurements, print the tables, write them as JSON and markdown."""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

from benchmarks.speed.common import (
    CONDITIONS,
    GENERATIONS,
    MEMORY_EPISODES,
    QUICK_GENERATIONS,
    QUICK_MEMORY_EPISODES,
    ROOT,
    TASKS,
)
from benchmarks.speed.ensemble import ensemble_costs, ensemble_markdown
from benchmarks.speed.memory import child_run, peak_memory
from benchmarks.speed.report import _fmt, jsonable, machine, markdown
from benchmarks.speed.rollouts import rollout_comparison
from benchmarks.speed.runs import logging_overhead, timed_run
from benchmarks.speed.scaling import scaling
from benchmarks.speed.targets import measure_targets, projected_grid, target_rows

DESCRIPTION = "Speed of pbrl on this machine: a script that prints tables and writes them as JSON (never a test)."


def targets(args, gens: dict, result: dict) -> None:
    """The targets table into result."""
    rounds = args.repeats or (1 if args.quick else 2)
    calls = 5 if args.quick else 20
    step_loop_repeats = 0 if "pendulum_xy" not in args.tasks else 2 if args.quick else 1
    measured = measure_targets(args.tasks, gens, rounds, calls, step_loop_repeats, result["logging"], result["memory"])
    result["targets_setup"] = {
        "rounds": rounds,
        "generations": {t: gens[t] for t in args.tasks},
        "model_calls": calls,
        "step_loop_per_round": step_loop_repeats,
    }
    result["targets_measured"] = measured
    result["targets"] = target_rows(measured)
    for r in result["targets"]:
        met = "" if r["met"] is None else " met" if r["met"] else " NOT MET"
        print(f"target {r['target']}: {_fmt(r['value'], r['unit'])} ({r['goal'] or 'report'}{met})", flush=True)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m benchmarks.speed",
        description=DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog="See the package docstring (benchmarks/speed/__init__.py) for what each number means.",
    )
    parser.add_argument(
        "--quick", action="store_true", help="fewer generations and repeats (2-3 minutes); numbers are rougher"
    )
    parser.add_argument("--tasks", nargs="+", default=list(TASKS), choices=TASKS)
    parser.add_argument(
        "--conditions", nargs="+", default=list(CONDITIONS), choices=CONDITIONS, help="conditions of the runs table"
    )
    parser.add_argument(
        "--generations",
        type=int,
        default=None,
        help="generations per run (default: pendulum_xy 200, copy_memory 600; --quick 40, 200)",
    )
    parser.add_argument(
        "--json",
        type=Path,
        default=ROOT / "benchmarks" / "results" / "speed.json",
        help="where to write the results (a .md beside it gets the table)",
    )
    parser.add_argument(
        "--cpus", default="1", help="'1': pin to one CPU (default); 'all': no pinning; or a CPU list like '0' or '0,1'"
    )
    parser.add_argument(
        "--repeats",
        type=int,
        default=None,
        help="rounds of the target timings, the fastest kept (default 2; --quick 1)",
    )
    parser.add_argument("--no-targets", action="store_true", help="skip the targets table")
    parser.add_argument(
        "--no-scaling", action="store_true", help="skip the table of cost against population size and episode length"
    )
    parser.add_argument(
        "--scaling-generations",
        type=int,
        default=None,
        help="generations of each scaling point's longer run, beyond its first (default 8; --quick 3)",
    )
    parser.add_argument("--no-memory", action="store_true", help="skip the peak-memory subprocess runs")
    parser.add_argument(
        "--ensembles",
        nargs="+",
        type=int,
        metavar="K",
        help="only the ensemble table: the return model's cost per generation for each K (e.g. 1 3 5), into ensemble.json/.md beside --json",
    )
    parser.add_argument("--child-run", nargs=3, metavar=("TASK", "CONDITION", "EPISODES"), help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.child_run:
        task, condition, episodes = args.child_run
        child_run(task, condition, int(episodes))
        return 0

    if args.cpus != "all" and hasattr(os, "sched_setaffinity"):
        available = sorted(os.sched_getaffinity(0))
        cpus = {available[-1]} if args.cpus == "1" else {int(c) for c in args.cpus.split(",")}
        os.sched_setaffinity(0, cpus)  # inherited by the workers and the memory subprocesses

    gens = dict(QUICK_GENERATIONS if args.quick else GENERATIONS)
    if args.generations:
        gens = dict.fromkeys(gens, args.generations)
    result = {
        "command": " ".join(["python -m benchmarks.speed", *(argv if argv is not None else sys.argv[1:])]),
        "quick": args.quick,
    }
    result["machine"] = machine()
    t_start = time.perf_counter()

    if args.ensembles:
        gens_e = {t: g // 4 for t, g in gens.items()} if not args.generations else gens
        result.update(ensemble_costs(args.tasks, gens_e, args.ensembles, repeats=1 if args.quick else 2))
        result["loadavg_end"] = os.getloadavg()
        table = ensemble_markdown(result)
        print()
        print(table)
        out = args.json.with_name("ensemble.json")
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(json.dumps(result, indent=2, default=jsonable) + "\n")
        out.with_suffix(".md").write_text(table)
        print(f"written: {out} and {out.with_suffix('.md')} ({time.perf_counter() - t_start:.0f} s)")
        return 0

    for task in args.tasks:  # warm-up: imports and first-call costs stay out of the timings
        timed_run(task, "return_model", 1)
    result["runs"] = []
    for task in args.tasks:
        for condition in args.conditions:
            r = timed_run(task, condition, gens[task])
            result["runs"].append(r)
            print(
                f"{task:12s} {condition:13s} {r['generations']:5d} gen  {r['ms_per_generation']:7.2f} ms/gen "
                f"({r['cpu_ms_per_generation']:6.2f} CPU)  {r['s_per_100k_train_episodes']:6.1f} s/100k  "
                f"{r['log_bytes_per_episode']:6.0f} B/episode",
                flush=True,
            )

    result["rollouts"] = rollout_comparison(
        ours_repeats=5 if args.quick else 20, baseline_repeats=1 if args.quick else 3
    )
    ro = result["rollouts"]
    print(
        f"rollouts: pbrl {1e3 * ro['ours_median_s']:.2f} ms, step loop {1e3 * ro['baseline_median_s']:.0f} ms: {ro['speedup']:.0f}x",
        flush=True,
    )

    result["logging"] = []
    for task in args.tasks:
        o = logging_overhead(task, max(1, gens[task] // 2), pairs=1 if args.quick else 3)
        result["logging"].append(o)
        print(
            f"logging overhead {task}: {o['overhead_inside_log_pct']:.1f} % inside the log; on/off {o['overhead_pct']:+.1f} % wall",
            flush=True,
        )

    result["memory"] = []
    if not args.no_memory:
        budgets = QUICK_MEMORY_EPISODES if args.quick else MEMORY_EPISODES
        for task in args.tasks:
            mem = peak_memory(task, "return_model", budgets[task])
            result["memory"].append(mem)
            print(
                f"peak RSS {task}: "
                + ", ".join(f"{r['max_rss_mb']:.0f} MB at {r['train_episodes']}" for r in mem["runs"]),
                flush=True,
            )

    if not args.no_targets:
        targets(args, gens, result)

    if not args.no_scaling and "pendulum_xy" in args.tasks:
        n = args.scaling_generations or (3 if args.quick else 8)
        result["scaling"] = scaling(generations=n)

    result["projection"] = projected_grid(result["runs"])
    if result["projection"]:
        p = result["projection"]
        print(
            f"PROJECTION (not a measurement): full grid {p['runs']} runs, {p['wall_s'] / 60:.1f} min on {p['cores']} cores",
            flush=True,
        )
    result["loadavg_end"] = os.getloadavg()
    result["script_wall_s"] = time.perf_counter() - t_start
    table = markdown(result)
    print()
    print(table)
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps(result, indent=2, default=jsonable) + "\n")
    args.json.with_suffix(".md").write_text(table)
    print(f"written: {args.json} and {args.json.with_suffix('.md')} ({result['script_wall_s']:.0f} s)")
    return 0
