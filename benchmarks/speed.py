"""Speed of pbrl on this machine: a script that prints a table and writes it as JSON (never a test).

    python -m benchmarks.speed            # the full table, a few minutes
    python -m benchmarks.speed --quick    # fewer generations and repeats, under a minute

What it measures, all in this process unless said otherwise:

- every task x condition: one run of a few hundred generations through `pbrl.train.run` (logging
  on, the real MCAP log), timed end to end: generations per second, and seconds per 100k training
  episodes extrapolated linearly from it (a run's cost per generation is flat: one generation's
  work does not grow with the generation number, apart from the preference buffer's sampling);
- MCAP bytes on disk per logged episode (training and eval episodes) of those runs;
- logging overhead of the return-model run, two ways: the wall time spent inside `RunLog`'s
  methods over the time outside them (timed in the run itself: immune to the machine's speed
  drifting between runs), and the difference to runs with `RunLog` replaced by a writer that does
  nothing (`NullRunLog`, patched into `pbrl.train` here; pbrl itself is unchanged), on/off pairs
  interleaved, the fastest of each kept;
- rollouts: one generation's Pendulum-xy training rollouts (32 episodes x 200 steps, memory policy
  H 8, hidden 32-64) with `pbrl.rollout.rollout`, then right after it a step-loop baseline written
  the straightforward way: `gymnasium.make("Pendulum-v1")` under an ObservationWrapper that drops
  the velocity, 32 episodes one after another, one `env.step` and one small torch MLP forward per
  step, the same policies and reset seeds; the ratio of the two;
- peak resident memory (ru_maxrss) of one run in a fresh subprocess, at two budgets, to show it is
  flat in the number of episodes (what does grow is the preference buffer: 2 x T x C float32 per
  preference).

By default the process (and its subprocesses) is pinned to one CPU (`--cpus`), so "one core"
means one core. Wall-clock times count; CPU times are printed beside them, since on a shared
machine another process can take the core for a while (the JSON records the load average).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import os
import platform
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from collections import deque
from pathlib import Path
from unittest import mock

from pbrl.tasks import BUILTIN  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
TASKS = tuple(BUILTIN)[::-1]  # the task registry's built-in tasks (pbrl/tasks.py), Pendulum-xy first
CONDITIONS = ("return_model", "reward_model", "true_return", "no_memory")
GENERATIONS = {"pendulum_xy": 200, "copy_memory": 600}
QUICK_GENERATIONS = {"pendulum_xy": 40, "copy_memory": 200}
MEMORY_EPISODES = {"pendulum_xy": (3_200, 12_800), "copy_memory": (16_000, 64_000)}  # 100/400 and 500/2000 generations
QUICK_MEMORY_EPISODES = {"pendulum_xy": (1_600, 3_200), "copy_memory": (6_400, 12_800)}
EPISODES_PER_GENERATION = 32  # Table 1: 16 children + 16 parents, both tasks
PER_100K = 100_000


# ---------------------------------------------------------------------------------------------
# Runs


def compose(task: str, condition: str, episodes: int, seed: int = 0, extra: tuple[str, ...] = ()):
    """The RunConfig that `python -m pipelines.train task=... condition=... budget.episodes=...` runs."""
    from hydra import compose as hydra_compose
    from hydra import initialize_config_dir

    from pipelines.config_store import register
    from pipelines.train import to_run_config

    register()
    overrides = [f"task={task}", f"condition={condition}", f"budget.episodes={episodes}", f"seed={seed}", "log.progress=false", *extra]
    with initialize_config_dir(version_base="1.3", config_dir=str(ROOT / "conf")):
        return to_run_config(hydra_compose(config_name="train", overrides=overrides))


class NullRunLog:
    """RunLog's interface, writing nothing: `pbrl.train` with logging off."""

    def __init__(self, path, metadata, chunk_size=0, compression="none"):
        from pbrl.log import schema

        self.path = Path(path)
        self.counts = dict.fromkeys(schema.TOPICS, 0)

    def episodes(self, *args, **kwargs) -> None:
        pass

    def preference(self, **fields) -> None:
        pass

    def model_round(self, **fields) -> None:
        pass

    def generation(self, **fields) -> None:
        pass

    def copy_prefix(self, source, before_generation) -> None:
        pass

    def flush(self) -> None:
        pass

    def close(self, status, **info) -> None:
        pass


def _timed_run_log():
    """RunLog, with the wall time spent in its methods added up (class attribute `seconds`)."""
    from pbrl.log.writer import RunLog

    class TimedRunLog(RunLog):
        seconds = 0.0

    for name in ("__init__", "episodes", "preference", "model_round", "generation", "flush", "close"):
        def timed(self, *args, _method=getattr(RunLog, name), **kwargs):
            t0 = time.perf_counter()
            try:
                return _method(self, *args, **kwargs)
            finally:
                TimedRunLog.seconds += time.perf_counter() - t0

        setattr(TimedRunLog, name, timed)
    return TimedRunLog


def timed_run(task: str, condition: str, generations: int, logging: bool = True, seed: int = 0, extra: tuple[str, ...] = ()) -> dict:
    """One run of `generations` generations in a fresh job directory; wall and CPU seconds, and the
    wall seconds spent inside the log's methods."""
    import pbrl.train

    cfg = compose(task, condition, generations * EPISODES_PER_GENERATION, seed, extra)
    log_class = _timed_run_log() if logging else NullRunLog
    with tempfile.TemporaryDirectory(prefix="pbrl-bench-") as tmp, mock.patch.object(pbrl.train, "RunLog", log_class):
        job = Path(tmp) / "job"
        wall0, cpu0 = time.perf_counter(), time.process_time()
        summary = pbrl.train.run(cfg, job)
        wall, cpu = time.perf_counter() - wall0, time.process_time() - cpu0
        log_bytes = (job / "log.mcap").stat().st_size if logging else 0
    logged = summary.episodes + summary.eval_episodes
    return {
        "task": task, "condition": condition, "logging": logging, "generations": summary.generations,
        "train_episodes": summary.episodes, "eval_episodes": summary.eval_episodes, "preferences": summary.preferences,
        "wall_s": wall, "cpu_s": cpu, "generations_per_s": summary.generations / wall,
        "ms_per_generation": 1e3 * wall / summary.generations, "cpu_ms_per_generation": 1e3 * cpu / summary.generations,
        "s_per_100k_train_episodes": wall * PER_100K / summary.episodes,
        "cpu_s_per_100k_train_episodes": cpu * PER_100K / summary.episodes,
        "log_bytes": log_bytes, "log_bytes_per_episode": log_bytes / logged if logging else None,
        "log_s": log_class.seconds if logging else 0.0,
        "log_share_pct": 100 * log_class.seconds / wall if logging else 0.0,
        "preferences_per_generation": summary.preferences / summary.generations,
        # the training schedule decides how many TCN steps a generation costs
        "train": {k: v for k, v in vars(cfg.train).items()}, "tcn_folded": _tcn_folded(),
    }  # fmt: skip


def _tcn_folded() -> bool:
    import pbrl.models.tcn

    return bool(getattr(pbrl.models.tcn, "FOLDED", False))


def logging_overhead(task: str, generations: int, pairs: int) -> dict:
    """Return-model runs with logging on and off, interleaved; the fastest of each compared."""
    on, off = [], []
    for _ in range(pairs):
        on.append(timed_run(task, "return_model", generations, logging=True))
        off.append(timed_run(task, "return_model", generations, logging=False))
    best_on, best_off = min(r["wall_s"] for r in on), min(r["wall_s"] for r in off)
    cpu_on, cpu_off = min(r["cpu_s"] for r in on), min(r["cpu_s"] for r in off)
    inside = min(r["log_s"] / (r["wall_s"] - r["log_s"]) for r in on)
    return {
        "task": task, "generations": generations, "pairs": pairs,
        # time inside RunLog's methods over the time outside them, in the logging-on runs: the
        # direct measure, immune to the machine's speed drifting between the on and off runs
        "overhead_inside_log_pct": 100 * inside,
        "wall_s_on": [r["wall_s"] for r in on], "wall_s_off": [r["wall_s"] for r in off],
        "cpu_s_on": [r["cpu_s"] for r in on], "cpu_s_off": [r["cpu_s"] for r in off],
        "overhead_pct": 100 * (best_on - best_off) / best_off, "cpu_overhead_pct": 100 * (cpu_on - cpu_off) / cpu_off,
        "log_bytes_per_episode": on[0]["log_bytes_per_episode"],
    }  # fmt: skip


# ---------------------------------------------------------------------------------------------
# Rollouts: ours against the straightforward step loop


def rollout_comparison(ours_repeats: int, baseline_repeats: int, seed: int = 0) -> dict:
    import gymnasium as gym
    import numpy as np
    import torch

    import pbrl.envs  # noqa: F401  (registers the envs)
    from pbrl import rng as rngs
    from pbrl.policy import PolicySpec, init_population
    from pbrl.rollout import rollout

    torch.set_num_threads(1)
    n, steps, history = 32, 200, 8
    spec = PolicySpec(obs_dim=2, act_dim=1, history=history, hidden=(32, 64))
    streams = rngs.streams(seed)
    params = init_population(spec, n, streams["policy_init"])
    seeds = rngs.reset_seeds(streams["train_seeds"], n)

    env = gym.make_vec("pbrl/PendulumXY-v0", num_envs=n, vectorization_mode="vector_entry_point")
    ours, ours_returns = [], None
    for _ in range(ours_repeats):
        t0 = time.perf_counter()
        eps = rollout(env, spec, params, seeds, steps)
        ours.append(time.perf_counter() - t0)
        ours_returns = eps.returns
    env.close()

    class HideVelocity(gym.ObservationWrapper):
        """Pendulum-v1 with the angular velocity removed: [cos θ, sin θ]."""

        def __init__(self, env):
            super().__init__(env)
            self.observation_space = gym.spaces.Box(-1.0, 1.0, (2,), np.float32)

        def observation(self, observation):
            return observation[:2]

    def mlp(row: np.ndarray) -> torch.nn.Module:
        layers = []
        for i, (w, b, fan_in, fan_out) in enumerate(spec.layout):
            linear = torch.nn.Linear(fan_in, fan_out)
            with torch.no_grad():
                linear.weight.copy_(torch.from_numpy(row[w:b].reshape(fan_in, fan_out).T.copy()))
                linear.bias.copy_(torch.from_numpy(row[b : b + fan_out]))
            layers.append(linear)
            if i < len(spec.layout) - 1:
                layers.append(torch.nn.ReLU())
        return torch.nn.Sequential(*layers)

    policies = [mlp(params[i]) for i in range(n)]
    base_env = HideVelocity(gym.make("Pendulum-v1"))
    low, high = base_env.action_space.low, base_env.action_space.high

    def baseline() -> np.ndarray:
        returns = np.zeros(n)
        for i in range(n):  # 32 episodes one after another
            obs, _ = base_env.reset(seed=int(seeds[i]))
            window = deque([np.zeros(2, np.float32)] * history, maxlen=history)
            for _ in range(steps):
                window.append(obs)
                with torch.no_grad():
                    action = policies[i](torch.from_numpy(np.concatenate(window))).numpy()
                obs, reward, terminated, truncated, _ = base_env.step(np.clip(action, low, high))
                returns[i] += reward
        return returns

    base, base_returns = [], None
    for _ in range(baseline_repeats):
        t0 = time.perf_counter()
        base_returns = baseline()
        base.append(time.perf_counter() - t0)
    base_env.close()
    ours_s, base_s = statistics.median(ours), statistics.median(base)
    return {
        "episodes": n, "steps": steps, "policy": "H 8, hidden 32-64 (2721 weights)",
        "ours_s": ours, "baseline_s": base, "ours_median_s": ours_s, "baseline_median_s": base_s,
        "speedup": base_s / ours_s,
        # The baseline computes the same episodes (torch's float32 MLP instead of numpy's):
        "max_abs_return_difference": float(np.max(np.abs(ours_returns - base_returns))),
        "mean_abs_return": float(np.mean(np.abs(ours_returns))),
    }  # fmt: skip


# ---------------------------------------------------------------------------------------------
# Peak memory, in fresh subprocesses


def child_run(task: str, condition: str, episodes: int) -> None:
    """Entry point of the memory subprocess: one run, then its peak RSS as a JSON line."""
    generations = episodes // EPISODES_PER_GENERATION
    result = timed_run(task, condition, generations)
    result["max_rss_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024  # KiB on Linux
    result["rss_end_mb"] = _current_rss_mb()
    print(json.dumps(result))


def _current_rss_mb() -> float | None:
    with contextlib.suppress(OSError, StopIteration):
        line = next(line for line in open("/proc/self/status") if line.startswith("VmRSS:"))
        return int(line.split()[1]) / 1024
    return None


def peak_memory(task: str, condition: str, budgets: tuple[int, ...]) -> dict:
    runs = []
    for episodes in budgets:
        out = subprocess.run(
            [sys.executable, "-m", "benchmarks.speed", "--child-run", task, condition, str(episodes), *([] if _tcn_folded() else ["--tcn-per-episode"])],
            cwd=ROOT, capture_output=True, text=True, check=True,
        )  # fmt: skip
        r = json.loads(out.stdout.strip().splitlines()[-1])
        runs.append({k: r[k] for k in ("train_episodes", "generations", "preferences", "max_rss_mb", "rss_end_mb", "wall_s")})
    growth = runs[-1]["max_rss_mb"] - runs[0]["max_rss_mb"]
    return {"task": task, "condition": condition, "runs": runs, "growth_mb": growth}


# ---------------------------------------------------------------------------------------------
# Report


def machine() -> dict:
    import numpy
    import torch

    model = ""
    with contextlib.suppress(OSError):
        model = next((line.split(":", 1)[1].strip() for line in open("/proc/cpuinfo") if line.startswith("model name")), "")
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True, text=True).stdout.strip()
    dirty = bool(subprocess.run(["git", "status", "--porcelain", "--", "pbrl"], cwd=ROOT, capture_output=True, text=True).stdout.strip())
    return {
        "cpu": model or platform.processor(), "cpus_online": os.cpu_count(),
        "pinned_to": sorted(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else None,
        "python": platform.python_version(), "numpy": numpy.__version__, "torch": torch.__version__,
        "platform": platform.platform(), "git": commit + ("+dirty" if dirty else ""),
        "loadavg_start": os.getloadavg(),
    }  # fmt: skip


def markdown(result: dict) -> str:
    m = result["machine"]
    pinned = m["pinned_to"]
    lines = [
        f"Machine: {m['cpu']}, {m['cpus_online']} CPUs online, run pinned to {len(pinned) if pinned else 'all'} "
        f"({'CPU ' + ','.join(map(str, pinned)) if pinned else ''}); Python {m['python']}, numpy {m['numpy']}, "
        f"torch {m['torch']}; pbrl {m['git']}; load average {m['loadavg_start'][0]:.2f} at start, "
        f"{result['loadavg_end'][0]:.2f} at the end.",
        "",
        "| task | condition | generations measured | generations/s | s per 100k training episodes | CPU s per 100k | MCAP bytes/episode | preferences/generation |",
        "| --- | --- | ---: | ---: | ---: | ---: | ---: | ---: |",
    ]
    for r in result["runs"]:
        lines.append(
            f"| {r['task']} | {r['condition']} | {r['generations']} | {r['generations_per_s']:.1f} | "
            f"{r['s_per_100k_train_episodes']:.1f} | {r['cpu_s_per_100k_train_episodes']:.1f} | {r['log_bytes_per_episode']:.0f} | "
            f"{r['preferences_per_generation']:.1f} |"
        )
    lines += [
        "",
        "Seconds per 100k training episodes are extrapolated linearly from the run of the number of generations "
        "shown (32 training + 8 eval episodes per generation), logging on. Model conditions take "
        f"{_schedule(result['runs'])}; the TCN uses {'batch-folded (default)' if result['runs'][0]['tcn_folded'] else 'per-episode (--tcn-per-episode)'} convolutions.",
        "",
        "| measurement | value |",
        "| --- | --- |",
    ]
    ro = result["rollouts"]
    lines.append(
        f"| one generation's Pendulum-xy rollouts, 32 x 200 steps, memory policy: pbrl | {1e3 * ro['ours_median_s']:.1f} ms (median of {len(ro['ours_s'])}) |"
    )
    lines.append(
        f"| the same with gymnasium.make('Pendulum-v1') + ObservationWrapper, one env.step and one torch MLP forward per step | "
        f"{1e3 * ro['baseline_median_s']:.0f} ms (median of {len(ro['baseline_s'])}) |"
    )
    lines.append(f"| speedup, baseline / pbrl | {ro['speedup']:.0f}x |")
    for o in result["logging"]:
        lines.append(
            f"| logging overhead, {o['task']} return model ({o['generations']} generations, best of {o['pairs']} on/off) | "
            f"{o['overhead_inside_log_pct']:.1f} % (time inside the log's methods / the rest); on/off difference {o['overhead_pct']:+.1f} % wall |"
        )
    for mem in result["memory"]:
        runs = mem["runs"]
        desc = ", ".join(
            f"{r['max_rss_mb']:.0f} MB at {r['train_episodes']} episodes ({r['preferences']} preferences; {r['rss_end_mb']:.0f} MB at the end)"
            for r in runs
        )  # fmt: skip
        lines.append(f"| peak RSS (ru_maxrss), {mem['task']} {mem['condition']}, fresh process | {desc}: {mem['growth_mb']:+.1f} MB |")
    return "\n".join(lines) + "\n"


def _schedule(runs: list[dict]) -> str:
    t = runs[0]["train"]
    per_pref = t.get("steps_per_preference", 0)
    steps = f"{t['steps_per_generation']} + {per_pref} per preference" if per_pref else f"{t['steps_per_generation']}"
    return f"{steps} Adam steps per generation on minibatches of {t['batch_size']} pairs"


def ensemble_costs(tasks: list[str], generations: dict[str, int], sizes: list[int], repeats: int = 2) -> dict:
    """Cost per generation of the return model as an ensemble of K members (`model.ensemble`, one
    batched net), K = 1 being today's single model (the same numbers as before the ensemble). The
    same seed for every K; the fastest of `repeats` runs is kept. Preferences per generation are
    printed beside it: a better or worse model asks more or fewer, and each costs one Adam step."""
    rows = []
    for task in tasks:
        timed_run(task, "return_model", 1, extra=(f"model.ensemble={max(sizes)}",))  # warm-up
        for k in sizes:
            best = min((timed_run(task, "return_model", generations[task], extra=(f"model.ensemble={k}",)) for _ in range(repeats)),
                       key=lambda r: r["wall_s"])  # fmt: skip
            rows.append({"task": task, "ensemble": k, **{key: best[key] for key in (
                "generations", "ms_per_generation", "cpu_ms_per_generation", "preferences_per_generation", "s_per_100k_train_episodes")}})  # fmt: skip
            print(f"{task:12s} K={k}  {best['ms_per_generation']:7.2f} ms/gen ({best['cpu_ms_per_generation']:6.2f} CPU)  "
                  f"{best['preferences_per_generation']:.2f} preferences/gen", flush=True)  # fmt: skip
    for r in rows:
        one = next(x for x in rows if x["task"] == r["task"] and x["ensemble"] == 1) if 1 in sizes else None
        r["cpu_vs_single"] = r["cpu_ms_per_generation"] / one["cpu_ms_per_generation"] if one else None
    return {"ensembles": rows}


def ensemble_markdown(result: dict) -> str:
    lines = ["| task | K | generations | ms per generation | CPU ms per generation | CPU vs K = 1 | preferences per generation |",
             "| --- | --- | --- | --- | --- | --- | --- |"]  # fmt: skip
    for r in result["ensembles"]:
        ratio = f"{r['cpu_vs_single']:.2f}x" if r["cpu_vs_single"] else "–"
        lines.append(f"| {r['task']} | {r['ensemble']} | {r['generations']} | {r['ms_per_generation']:.1f} | {r['cpu_ms_per_generation']:.1f} | {ratio} | {r['preferences_per_generation']:.2f} |")
    m = result["machine"]
    lines += ["", f"One process pinned to one CPU; {m.get('cpu', '')}; load average (1, 5, 15 min) at the start {m.get('loadavg_start', '')}, at the end {result['loadavg_end']}; CPU times are this process's own."]
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m benchmarks.speed", description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog="See the module docstring (benchmarks/speed.py) for what each number means.",
    )  # fmt: skip
    parser.add_argument("--quick", action="store_true", help="fewer generations and repeats (under a minute); numbers are rougher")
    parser.add_argument("--tasks", nargs="+", default=list(TASKS), choices=TASKS)
    parser.add_argument("--conditions", nargs="+", default=list(CONDITIONS), choices=CONDITIONS)
    parser.add_argument("--generations", type=int, default=None, help="generations per run (default: pendulum_xy 200, copy_memory 600; --quick 40, 200)")
    parser.add_argument("--json", type=Path, default=ROOT / "benchmarks" / "results" / "speed.json", help="where to write the results (a .md beside it gets the table)")
    parser.add_argument("--cpus", default="1", help="'1': pin to one CPU (default); 'all': no pinning; or a CPU list like '0' or '0,1'")
    parser.add_argument("--no-memory", action="store_true", help="skip the peak-memory subprocess runs")
    parser.add_argument("--tcn-per-episode", action="store_true", help="measure the TCN with per-episode conv1d (pbrl.models.tcn.FOLDED = False: the numbers of pbrl before batch folding, bit for bit)")
    parser.add_argument("--ensembles", nargs="+", type=int, metavar="K", help="only the ensemble table: the return model's cost per generation for each K (e.g. 1 3 5), into ensemble.json/.md beside --json")
    parser.add_argument("--child-run", nargs=3, metavar=("TASK", "CONDITION", "EPISODES"), help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    sys.path.insert(0, str(ROOT))

    if args.tcn_per_episode:
        import pbrl.models.tcn

        pbrl.models.tcn.FOLDED = False
    if args.child_run:
        task, condition, episodes = args.child_run
        child_run(task, condition, int(episodes))
        return 0

    if args.cpus != "all" and hasattr(os, "sched_setaffinity"):
        available = sorted(os.sched_getaffinity(0))
        cpus = {available[-1]} if args.cpus == "1" else {int(c) for c in args.cpus.split(",")}
        os.sched_setaffinity(0, cpus)  # inherited by the memory subprocesses

    gens = dict(QUICK_GENERATIONS if args.quick else GENERATIONS)
    if args.generations:
        gens = dict.fromkeys(gens, args.generations)
    result = {"command": " ".join(["python -m benchmarks.speed", *(argv if argv is not None else sys.argv[1:])]), "quick": args.quick}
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
        out.write_text(json.dumps(result, indent=2, default=float) + "\n")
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
            print(f"{task:12s} {condition:13s} {r['generations']:5d} gen  {r['ms_per_generation']:7.2f} ms/gen "
                  f"({r['cpu_ms_per_generation']:6.2f} CPU)  {r['s_per_100k_train_episodes']:6.1f} s/100k  "
                  f"{r['log_bytes_per_episode']:6.0f} B/episode", flush=True)  # fmt: skip

    result["rollouts"] = rollout_comparison(ours_repeats=5 if args.quick else 20, baseline_repeats=1 if args.quick else 3)
    ro = result["rollouts"]
    print(f"rollouts: pbrl {1e3 * ro['ours_median_s']:.2f} ms, step loop {1e3 * ro['baseline_median_s']:.0f} ms: {ro['speedup']:.0f}x", flush=True)

    result["logging"] = []
    for task in args.tasks:
        o = logging_overhead(task, gens[task] // 2, pairs=1 if args.quick else 3)
        result["logging"].append(o)
        print(f"logging overhead {task}: {o['overhead_inside_log_pct']:.1f} % inside the log; on/off {o['overhead_pct']:+.1f} % wall", flush=True)

    result["memory"] = []
    if not args.no_memory:
        budgets = QUICK_MEMORY_EPISODES if args.quick else MEMORY_EPISODES
        for task in args.tasks:
            mem = peak_memory(task, "return_model", budgets[task])
            result["memory"].append(mem)
            print(f"peak RSS {task}: " + ", ".join(f"{r['max_rss_mb']:.0f} MB at {r['train_episodes']}" for r in mem["runs"]), flush=True)

    result["loadavg_end"] = os.getloadavg()
    result["script_wall_s"] = time.perf_counter() - t_start
    table = markdown(result)
    print()
    print(table)
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps(result, indent=2, default=float) + "\n")
    args.json.with_suffix(".md").write_text(table)
    print(f"written: {args.json} and {args.json.with_suffix('.md')} ({result['script_wall_s']:.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
