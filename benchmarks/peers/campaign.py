"""The planned peer campaign (issue 30): every run of benchmarks/peers/README.md's plan, one run per core.

    python benchmarks/peers/campaign.py --dry-run          # list the 32 runs (any Python; stdlib only)
    python benchmarks/peers/campaign.py --out runs/peers   # run them, 2 at a time (about 3 h on 2 cores)

Each run is `run_peer.py` under the peer venv, writing into OUT/<task>/<reward>-<algo>-<fragment>/seed<s>/;
a run whose summary.json exists is skipped, so the same command resumes a stopped campaign.

The grid:
- peers: PPO and RecurrentPPO on preferences, whole-episode fragments and imitation's default fragment
  length (100 steps; on Copy Memory's 7-step episodes only whole episodes are possible), seeds 0-3, each with
  the preference budget pbrl's return model asked in 100,000 episodes with the same seed
  (results/paper/runs.csv, condition return_model);
- references: PPO and RecurrentPPO on the true reward, seeds 0 and 1;
- wall-clock cap: 10 x pbrl's run time on the task (PBRL_RUN_S, this machine when quiet);
- the agent's env-step plan of a preference run (total_timesteps, which imitation spreads over its iterations)
  is AGENT_SHARE of the cap at the agent's pilot rate (PILOT_STEPS_PER_CPU_S, the true-reward pilots of the
  README); the references plan pbrl's 100,000 episodes and stop at the cap.
"""

from __future__ import annotations

import argparse
import csv
import shlex
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
PEER_PYTHON = HERE / ".venv" / "bin" / "python"
RUNS_CSV = ROOT / "results" / "paper" / "runs.csv"

EPISODE_STEPS = {"copy_memory": 7, "pendulum_xy": 200}
IMITATION_DEFAULT_FRAGMENT = 100
PBRL_RUN_S = {"copy_memory": 25.0, "pendulum_xy": 95.0}  # pbrl, 100k episodes, one core of this machine, quiet
CAP_FACTOR = 10.0
# env steps per CPU second of the true-reward pilots (README, "Pilot measurements"): about one quiet core
PILOT_STEPS_PER_CPU_S = {
    ("copy_memory", "ppo"): 1990,
    ("copy_memory", "recurrent_ppo"): 300,
    ("pendulum_xy", "ppo"): 1850,
    ("pendulum_xy", "recurrent_ppo"): 84,
}
AGENT_SHARE = 0.5
PREFERENCE_SEEDS = (0, 1, 2, 3)
REFERENCE_SEEDS = (0, 1)
ALGOS = ("ppo", "recurrent_ppo")


def pbrl_budgets(path: Path = RUNS_CSV) -> dict[tuple[str, int], int]:
    """(task, seed) -> preferences pbrl's return model asked in its 100k-episode run."""
    if not path.exists():
        raise SystemExit(f"{path} not found: give --runs-csv (pbrl's paper grid, results/paper/runs.csv)")
    out = {}
    with open(path, newline="") as f:
        for row in csv.DictReader(f):
            if row["condition"] == "return_model" and row["status"] == "complete":
                out[(row["task"], int(row["seed"]))] = int(row["preferences"])
    return out


def plan(budgets: dict[tuple[str, int], int]) -> list[tuple[str, list[str]]]:
    """(name, run_peer.py arguments) of every run, the longest (Pendulum-xy) first."""
    runs = []
    for task in ("pendulum_xy", "copy_memory"):
        cap = CAP_FACTOR * PBRL_RUN_S[task]
        fragments = ["whole"] + (["default"] if IMITATION_DEFAULT_FRAGMENT <= EPISODE_STEPS[task] else [])
        for algo in ALGOS:
            steps = int(round(AGENT_SHARE * cap * PILOT_STEPS_PER_CPU_S[(task, algo)], -4))
            for fragment in fragments:
                for seed in PREFERENCE_SEEDS:
                    if (task, seed) not in budgets:
                        raise SystemExit(f"no pbrl return_model run for {task} seed {seed} in the runs CSV")
                    args = ["--task", task, "--seed", str(seed), "--algo", algo, "--reward", "preferences"]
                    args += ["--fragment", fragment, "--comparisons", str(budgets[(task, seed)])]
                    args += ["--total-timesteps", str(steps), "--wall-cap", f"{cap:g}"]
                    runs.append((f"{task}/preferences-{algo}-{fragment}/seed{seed}", args))
        for algo in ALGOS:
            for seed in REFERENCE_SEEDS:
                args = ["--task", task, "--seed", str(seed), "--algo", algo, "--reward", "true_reward"]
                runs.append((f"{task}/true_reward-{algo}/seed{seed}", args + ["--wall-cap", f"{cap:g}"]))
    return runs


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", type=Path, default=ROOT / "runs" / "peers")
    p.add_argument("--jobs", type=int, default=2, help="runs at once (one per core)")
    p.add_argument("--only", default="", help="run only the runs whose name contains this")
    p.add_argument("--runs-csv", type=Path, default=RUNS_CSV)
    p.add_argument("--dry-run", action="store_true", help="print the runs' commands, run nothing")
    args = p.parse_args(argv)
    runs = [(n, a) for n, a in plan(pbrl_budgets(args.runs_csv)) if args.only in n]
    todo = [(n, a) for n, a in runs if not (args.out / n / "summary.json").exists()]
    if args.dry_run:
        for name, a in runs:
            cmd = [str(PEER_PYTHON), str(HERE / "run_peer.py"), *a, "--out", str(args.out / name)]
            print(("  " if (name, a) in todo else "# done: ") + shlex.join(cmd))
        print(f"# {len(runs)} runs, {len(todo)} to do", file=sys.stderr)
        return
    if not PEER_PYTHON.exists():
        raise SystemExit(f"{PEER_PYTHON} not found: python benchmarks/peers/make_env.py")
    running: list[tuple[str, subprocess.Popen]] = []
    failed = []
    while todo or running:
        while todo and len(running) < args.jobs:
            name, a = todo.pop(0)
            out = args.out / name
            out.mkdir(parents=True, exist_ok=True)
            log = open(out / "stdout.log", "w")
            cmd = [str(PEER_PYTHON), str(HERE / "run_peer.py"), *a, "--out", str(out)]
            running.append((name, subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, cwd=ROOT)))
            print(f"started {name}", flush=True)
        time.sleep(1.0)
        for item in list(running):
            name, proc = item
            if proc.poll() is not None:
                running.remove(item)
                print(f"{'done' if proc.returncode == 0 else 'FAILED'} {name}", flush=True)
                if proc.returncode != 0:
                    failed.append(name)
    if failed:
        raise SystemExit(f"{len(failed)} runs failed: {failed} (their stdout.log says why)")


if __name__ == "__main__":
    main()
