"""From nothing to the paper's figures in one command: the grid of runs, then the analysis report.

    python -m pipelines.reproduce                      # 64 runs (paper), joblib on all cores
    python -m pipelines.reproduce --quick              # 16 short runs, minutes
    python -m pipelines.reproduce --launcher submitit_slurm hydra.launcher.partition=cpu
    python -m pipelines.reproduce --quick seed=0 task=pendulum_xy budget.episodes=640

It runs two commands, streaming their output, and prints both before it starts them:

    python -m pipelines.train -m +experiment=<paper|quick> hydra/launcher=<config> hydra.sweep.dir=<dir> [overrides]
    python -m analysis.report <dir> -o <out>

Re-running the same command resumes: jobs whose log is complete are skipped, incomplete ones
resume from their last checkpoint (a job killed before its first checkpoint starts again, its
partial log kept aside in the job folder).
"""

from __future__ import annotations

import argparse
import os
import shlex
import subprocess
import sys
import time
from importlib.util import find_spec
from pathlib import Path

from analysis.commands.cli import Parser, UsageError, one_line_errors

# --launcher choice -> (config in hydra/launcher, plugin module it needs, extra to pip install)
LAUNCHERS: dict[str, tuple[str, str | None, str | None]] = {
    "basic": ("basic", None, None),
    "joblib": ("pbrl_joblib", "hydra_plugins.hydra_joblib_launcher", "joblib"),
    "submitit_local": ("pbrl_submitit_local", "hydra_plugins.hydra_submitit_launcher", "submitit"),
    "submitit_slurm": ("pbrl_submitit_slurm", "hydra_plugins.hydra_submitit_launcher", "submitit"),
    "ray": ("pbrl_ray", "hydra_plugins.hydra_ray_launcher", "ray"),
}
# Every run is single-threaded (threads: 1); keep BLAS/OpenMP pools in the runs at one thread too.
THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")

EPILOG = """\
launchers (conf/hydra/launcher/pbrl_*.yaml extend the plugins' own configs):
  basic           Hydra's own: the runs one after another in this process
  joblib          pbrl_joblib: parallel worker processes on this machine, one run per core
                  (default; hydra.launcher.n_jobs=N to change)          needs .[joblib]
  submitit_local  pbrl_submitit_local: one process per run through submitit, on this machine;
                  batches of <cores> runs (hydra.sweeper.max_batch_size) needs .[submitit]
  submitit_slurm  pbrl_submitit_slurm: a SLURM job array; set hydra.launcher.partition=... etc.
                                                                         needs .[submitit]
  ray             pbrl_ray: Ray tasks on a local Ray instance (or hydra.launcher.ray.init.address=auto
                  for a running cluster), one CPU per run                needs .[ray]

overrides are Hydra overrides for pipelines.train, e.g.
  seed=0,1                 sweep these seeds instead of the experiment's (command line wins)
  task=pendulum_xy         only this task
  condition=return_model,true_return
  budget.episodes=6400     a smaller budget for every run
  hydra.launcher.n_jobs=4  a launcher setting

resume: run the same command again; complete runs are skipped, incomplete ones resume from
their last checkpoint (one killed before its first checkpoint starts again).
"""


def build_parser() -> argparse.ArgumentParser:
    p = Parser(
        prog="python -m pipelines.reproduce",
        description=(
            "Run the paper's grid (2 tasks x 4 conditions x 8 seeds = 64 runs of 100k training\n"
            "episodes; 21 min on 2 cores, measured with the report, and about 10 GB of logs) with a Hydra\n"
            "launcher, then the analysis report over the sweep folder, and print where the figures\n"
            "are. --quick: 2 seeds x 6400 episodes, 16 runs, about 85 s on 2 cores (measured), 160 MB."
        ),
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument(
        "--quick",
        action="store_true",
        help="the small grid (+experiment=quick) instead of the paper's (+experiment=paper)",
    )
    p.add_argument(
        "--launcher", choices=sorted(LAUNCHERS), default="joblib", help="where the runs execute (default: joblib)"
    )
    p.add_argument(
        "--sweep-dir",
        type=Path,
        default=None,
        help="folder of the runs (default: multirun/paper or multirun/quick); the same folder resumes",
    )
    p.add_argument(
        "--out",
        "-o",
        type=Path,
        default=None,
        help="folder for the report and figures (default: reports/paper or reports/quick)",
    )
    p.add_argument("--no-report", action="store_true", help="only run the grid")
    p.add_argument("--report-only", action="store_true", help="only run the report over an existing sweep folder")
    p.add_argument("--dry-run", action="store_true", help="print the commands and exit")
    p.add_argument(
        "overrides", nargs="*", metavar="OVERRIDE", help="Hydra overrides passed to pipelines.train (see below)"
    )
    return p


def commands(args: argparse.Namespace) -> tuple[list[str], list[str], Path, Path]:
    """(train command, report command, sweep dir, report dir) for parsed arguments."""
    experiment = "quick" if args.quick else "paper"
    sweep_dir = args.sweep_dir or Path("multirun") / experiment
    out = args.out or Path("reports") / experiment
    config, _, _ = LAUNCHERS[args.launcher]
    train = [
        sys.executable,
        "-m",
        "pipelines.train",
        "-m",
        f"+experiment={experiment}",
        f"hydra/launcher={config}",
        f"hydra.sweep.dir={sweep_dir}",
    ]
    given = {o.split("=", 1)[0].lstrip("+~") for o in args.overrides}
    if args.launcher != "basic" and "log.progress" not in given:
        train.append("log.progress=false")  # parallel runs' progress bars would garble one terminal
    if args.launcher == "submitit_local" and "hydra.sweeper.max_batch_size" not in given:
        train.append(f"hydra.sweeper.max_batch_size={os.cpu_count() or 1}")  # it starts a whole batch at once
    train += args.overrides
    report = [sys.executable, "-m", "analysis.report", str(sweep_dir), "-o", str(out)]
    return train, report, sweep_dir, out


def _missing_plugin(launcher: str) -> str | None:
    _, module, extra = LAUNCHERS[launcher]
    if module is None:
        return None
    try:
        found = find_spec(module) is not None
    except ModuleNotFoundError:
        found = False
    return None if found else f"--launcher {launcher} needs {module}: pip install -e '.[{extra}]'"


def _run(cmd: list[str], env: dict[str, str]) -> tuple[int, float]:
    print("+ " + shlex.join(cmd), flush=True)
    start = time.perf_counter()
    rc = subprocess.run(cmd, env=env).returncode  # output streams straight through
    return rc, time.perf_counter() - start


def _figures(out: Path) -> list[Path]:
    return sorted(p for p in out.rglob("*") if p.suffix.lower() in (".png", ".pdf", ".svg"))


@one_line_errors
def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_intermixed_args(argv)
    if args.no_report and args.report_only:
        parser.error("--no-report and --report-only exclude each other")
    train, report, sweep_dir, out = commands(args)
    if args.report_only and not args.dry_run and not sweep_dir.is_dir():
        raise UsageError(f"{sweep_dir}: no such folder; --report-only needs the grid's runs there (--sweep-dir)")
    if args.dry_run:
        if not args.report_only:
            print(shlex.join(train))
        if not args.no_report:
            print(shlex.join(report))
        return 0
    if not args.report_only and (problem := _missing_plugin(args.launcher)):
        print(f"error: {problem}", file=sys.stderr)
        return 2
    if not args.no_report and find_spec("analysis.report") is None:
        print("error: analysis.report is missing; use --no-report to run only the grid", file=sys.stderr)
        return 2

    env = dict(os.environ)
    for var in THREAD_VARS:
        env.setdefault(var, "1")
    total = time.perf_counter()
    if not args.report_only:
        rc, wall = _run(train, env)
        print(f"grid: exit {rc} after {wall:.0f} s; runs in {sweep_dir}", flush=True)
        if rc != 0:
            print(
                "the grid did not finish: run the same command again to resume (complete runs are skipped), "
                "or add --report-only for a report over the runs there are",
                file=sys.stderr,
            )
            return rc
    if args.no_report:
        return 0
    rc, wall = _run(report, env)
    if rc != 0:
        return rc  # the report printed its one line
    figures = _figures(out)
    print(f"report: {wall:.0f} s; {len(figures)} figure(s) in {out.resolve()}:")
    for f in figures:
        print(f"  {f}")
    print(f"total {time.perf_counter() - total:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
