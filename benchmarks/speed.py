"""Speed of pbrl on this machine: a script that prints tables and writes them as JSON (never a test).

    python -m benchmarks.speed                  # everything, before and after, several minutes
    python -m benchmarks.speed --quick          # fewer generations and repeats, 2-3 minutes
    python -m benchmarks.speed --before none    # no comparison with the code before the speed work
    python -m benchmarks.speed --no-scaling --no-memory

Results go to benchmarks/results/speed.json and speed.md (`--json`). What the numbers mean, all
measured in one call on this machine, one thread, the process pinned to one CPU (`--cpus`):

Targets (issue 14), each with its measured value, its goal, met or not, and the same measurement
of the code at `--before REV` (default 616c425, the last commit before the speed work):
- generation vs step loop: a whole Pendulum-xy generation through `pbrl.train.run` (32 training +
  8 eval episodes, selection, the model's prediction and training where the condition has one,
  logging on: `timed_run(...)["ms_per_generation"]`, a run's wall time over its generations)
  against the step-loop generation: gymnasium.make("Pendulum-v1") under an ObservationWrapper that
  drops the velocity, 32 episodes one after another, one `env.step` and one small torch MLP forward
  per step (see "rollouts" below). The ratio step loop / pbrl; goals >= 100x (true return), >= 14x
  (return model, reward model);
- Copy Memory return model: the same run's seconds per 100k training episodes (wall time x 100k /
  training episodes of the run); goal <= 20 s;
- logging overhead (`logging_overhead`): wall time inside `RunLog`'s methods over the time outside
  them, in the return-model run (the overhead over a run that logs nothing); goal <= 5 %;
- memory flat: peak RSS growth between the two budgets of `peak_memory` (fresh processes); goal:
  <= 5 % of the smaller budget's peak (the preference buffer, 2 x T x C float32 per preference,
  is the one thing that grows);
- the model's share (`model_throughput`, a report, no goal): GFLOP/s of the TCN's training step
  (`ReturnModel.train_round`: a bootstrap minibatch of 16 pairs of the task's episodes, both sides
  in one forward, backward, Adam) and of its prediction (`ReturnModel.predict` on 40 episodes, no
  grad), the net's useful FLOPs counted by hand (`tcn_flops`: 2 per multiply-add of the
  convolutions, downsample and head, forward and backward; elementwise ops, Adam and weight norm
  not counted; the test checks it against torch's FlopCounterMode on the straightforward conv1d
  net), each beside what
  torch.matmul achieves on the same core for GEMMs of the same total FLOPs in the convolutions'
  im2col shape (M = episodes x T, K = channels x kernel size, N = channels) and for a large
  1024^3 GEMM, so the gap to the arithmetic limit shows.
"Before" runs the same measuring code (this file, loaded by path) in a worker process whose
sys.path puts a copy of the old commit's tree first (`git archive REV pbrl pipelines conf` into a
temporary directory, removed at the end), so pbrl, pipelines and conf/ are the old ones. The
generation timings and the model's share are interleaved (before, after, then after, before, ...:
`--repeats` rounds) and the fastest of each kept, so drift of the machine hits both; both sides run
in worker processes of the same kind. The step loop is measured once per round (twice with
--quick) and its fastest kept; both ratios divide by it. Logging overhead and (not with --quick)
peak memory of the old code are measured once, after the current code's.

How cost grows (`scaling`, current code only): the marginal ms per generation of the true-return
and return-model Pendulum-xy conditions against population size (P parents, P children: 2P
training episodes + 8 eval episodes per generation) and episode length T. It is the difference
of a 1-generation and a (1 + n)-generation run over n (`--scaling-generations`), so set-up,
warm-up and the final log and artifacts drop out; wall and CPU time (CPU time is what another
process's use of the core does not inflate). Episode length is patched in the benchmark only (`episode_length`: the task
registry's steps and the vector env's max_episode_steps; pbrl's Pendulum-xy has 200 steps). The
per training-episode-step cost (ms per generation / (2P x T)) lets one extrapolate.

The existing tables:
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
  H 8, hidden 32-64) with `pbrl.rollout.rollout`, then right after it the step-loop baseline
  (`step_loop`), the same policies and reset seeds; the ratio of the medians;
- peak resident memory (ru_maxrss) of one run in a fresh subprocess, at two budgets, to show it is
  flat in the number of episodes.

Projected full grid: 2 tasks x 4 conditions x 8 seeds x 100k training episodes, from the runs
table's seconds per 100k, 64 runs spread over 2 cores with no slowdown from running two at once:
a PROJECTION, not a measurement (the grid itself is timed separately).

By default the process (and its subprocesses) is pinned to one CPU (`--cpus`), so "one core"
means one core. Wall-clock times count; CPU times are printed beside them, since on a shared
machine another process can take the core for a while (the JSON records the load average).
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import io
import json
import math
import os
import platform
import resource
import statistics
import subprocess
import sys
import tarfile
import tempfile
import time
import traceback
from collections import deque
from pathlib import Path
from unittest import mock

from pbrl.tasks import BUILTIN  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]  # this checkout: where results are written, and the code measured as "after"
CODE_ROOT = ROOT  # where pbrl, pipelines and conf/ come from; a "before" worker sets it to the old tree
BEFORE = "616c425"  # the last commit before the speed work (issue 14)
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


def compose(task: str, condition: str, episodes: int, seed: int = 0, extra: tuple[str, ...] = (), root: Path | None = None):
    """The RunConfig that `python -m pipelines.train task=... condition=... budget.episodes=...` runs,
    composed from root/conf (default `CODE_ROOT`)."""
    from hydra import compose as hydra_compose
    from hydra import initialize_config_dir

    from pipelines.config_store import register
    from pipelines.train import to_run_config

    register()
    overrides = [f"task={task}", f"condition={condition}", f"budget.episodes={episodes}", f"seed={seed}", "log.progress=false", *extra]
    with initialize_config_dir(version_base="1.3", config_dir=str(Path(root or CODE_ROOT) / "conf")):
        return to_run_config(hydra_compose(config_name="train", overrides=overrides))


class NullRunLog:
    """RunLog's interface, writing nothing: `pbrl.train` with logging off."""

    def __init__(self, path, metadata, chunk_size=0, compression="none"):
        from pbrl.log import schema

        self.path = Path(path)
        self.counts = dict.fromkeys(schema.TOPICS, 0)
        self.listeners = []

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

    def attach(self, name, data, media_type="") -> None:
        pass

    def flush(self) -> None:
        pass

    def sync(self) -> None:
        pass

    def close(self, status, **info) -> None:
        pass


def _timed_run_log():
    """RunLog, with the wall time spent in its methods added up (class attribute `seconds`)."""
    from pbrl.log.writer import RunLog

    class TimedRunLog(RunLog):
        seconds = 0.0

    for name in ("__init__", "episodes", "preference", "model_round", "generation", "attach", "flush", "sync", "close"):
        if not hasattr(RunLog, name):  # an older or newer writer without it
            continue

        def timed(self, *args, _method=getattr(RunLog, name), **kwargs):
            t0 = time.perf_counter()
            try:
                return _method(self, *args, **kwargs)
            finally:
                TimedRunLog.seconds += time.perf_counter() - t0

        setattr(TimedRunLog, name, timed)
    return TimedRunLog


def timed_run(task: str, condition: str, generations: int, logging: bool = True, seed: int = 0, extra: tuple[str, ...] = (),
              population: int | None = None, steps: int | None = None) -> dict:  # fmt: skip
    """One run of `generations` generations in a fresh job directory; wall and CPU seconds, and the
    wall seconds spent inside the log's methods. population P: P parents and P children
    (`task.population=P task.children=P`) instead of the task's; steps: every episode this long
    (`episode_length`, Pendulum-xy only) instead of the task's."""
    import pbrl.train

    per_generation = EPISODES_PER_GENERATION if population is None else 2 * population
    if population is not None:
        extra = (*extra, f"task.population={population}", f"task.children={population}")
    cfg = compose(task, condition, generations * per_generation, seed, extra)
    log_class = _timed_run_log() if logging else NullRunLog
    with (
        tempfile.TemporaryDirectory(prefix="pbrl-bench-") as tmp,
        mock.patch.object(pbrl.train, "RunLog", log_class),
        episode_length(task, steps),
    ):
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
        "population": cfg.task.population, "children": cfg.task.children, "steps": steps,
        # the training schedule decides how many TCN steps a generation costs
        "train": {k: v for k, v in vars(cfg.train).items()},
    }  # fmt: skip


@contextlib.contextmanager
def episode_length(task: str, steps: int | None):
    """Inside it, every episode of the built-in task has `steps` steps (None: unchanged), for the
    benchmark only: the task registry's entry (`pbrl.tasks.BUILTIN`, which `task_env` reads) gets
    a `dataclasses.replace`d TaskEnv, and `make_vec` (in pbrl.tasks and where it was imported by
    name, pbrl.train) builds `PendulumXYVecEnv(num_envs, max_episode_steps=steps)`."""
    if steps is None:
        yield
        return
    if task != "pendulum_xy":
        raise ValueError(f"episode length is patched for pendulum_xy only, not {task!r}")
    import pbrl.tasks
    import pbrl.train
    from pbrl.envs.pendulum_xy import PendulumXYVecEnv

    patched = dataclasses.replace(pbrl.tasks.BUILTIN[task], steps=steps)
    original_make_vec, original_task_env = pbrl.tasks.make_vec, pbrl.tasks.task_env

    def ours(task_cfg) -> bool:
        return task_cfg.name == task and not getattr(task_cfg, "env_id", "")

    def make_vec(task_cfg, num_envs: int):
        return PendulumXYVecEnv(num_envs, max_episode_steps=steps) if ours(task_cfg) else original_make_vec(task_cfg, num_envs)

    def task_env(task_cfg):
        return patched if ours(task_cfg) else original_task_env(task_cfg)

    with contextlib.ExitStack() as stack:
        stack.enter_context(mock.patch.dict(pbrl.tasks.BUILTIN, {task: patched}))
        for module in (pbrl.tasks, pbrl.train):
            for name, function in (("make_vec", make_vec), ("task_env", task_env)):
                if hasattr(module, name):
                    stack.enter_context(mock.patch.object(module, name, function))
        yield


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


STEP_LOOP = {"episodes": 32, "steps": 200, "history": 8, "hidden": (32, 64)}  # one Pendulum-xy generation's training episodes


def _pendulum_population(seed: int):
    """The policies and reset seeds both rollouts play: PolicySpec, params (32, 2721), seeds (32,)."""
    from pbrl import rng as rngs
    from pbrl.policy import PolicySpec, init_population

    n = STEP_LOOP["episodes"]
    spec = PolicySpec(obs_dim=2, act_dim=1, history=STEP_LOOP["history"], hidden=STEP_LOOP["hidden"])
    streams = rngs.streams(seed)
    params = init_population(spec, n, streams["policy_init"])
    return spec, params, rngs.reset_seeds(streams["train_seeds"], n)


def step_loop(repeats: int, seed: int = 0) -> dict:
    """The step-loop generation, written the straightforward way: gymnasium.make("Pendulum-v1")
    under an ObservationWrapper that drops the velocity, 32 episodes one after another, one
    `env.step` and one small torch MLP forward (the policy's weights) per step. Wall seconds of
    each of `repeats` generations, and the returns (32,)."""
    import gymnasium as gym
    import numpy as np
    import torch

    torch.set_num_threads(1)
    spec, params, seeds = _pendulum_population(seed)
    n, steps, history = STEP_LOOP["episodes"], STEP_LOOP["steps"], STEP_LOOP["history"]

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

    def generation() -> np.ndarray:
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

    obs, _ = base_env.reset(seed=0)  # warm-up: torch's and gymnasium's first calls stay out of the timings
    with torch.no_grad():
        policies[0](torch.zeros(2 * history))
    base_env.step(np.zeros(1, np.float32))
    times, returns = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        returns = generation()
        times.append(time.perf_counter() - t0)
    base_env.close()
    return {"s": times, "returns": returns.tolist(), **{k: list(v) if isinstance(v, tuple) else v for k, v in STEP_LOOP.items()}}


def rollout_comparison(ours_repeats: int, baseline_repeats: int, seed: int = 0) -> dict:
    import gymnasium as gym
    import numpy as np

    import torch

    import pbrl.envs  # noqa: F401  (registers the envs)
    from pbrl.rollout import rollout

    torch.set_num_threads(1)
    spec, params, seeds = _pendulum_population(seed)
    n, steps = STEP_LOOP["episodes"], STEP_LOOP["steps"]
    env = gym.make_vec("pbrl/PendulumXY-v0", num_envs=n, vectorization_mode="vector_entry_point")
    ours, ours_returns = [], None
    for _ in range(ours_repeats):
        t0 = time.perf_counter()
        eps = rollout(env, spec, params, seeds, steps)
        ours.append(time.perf_counter() - t0)
        ours_returns = eps.returns
    env.close()

    base = step_loop(baseline_repeats, seed)
    base_returns = np.array(base["returns"])
    ours_s, base_s = statistics.median(ours), statistics.median(base["s"])
    return {
        "episodes": n, "steps": steps, "policy": "H 8, hidden 32-64 (2721 weights)",
        "ours_s": ours, "baseline_s": base["s"], "ours_median_s": ours_s, "baseline_median_s": base_s,
        "speedup": base_s / ours_s,
        # The baseline computes the same episodes (torch's float32 MLP instead of pbrl's compiled one):
        "max_abs_return_difference": float(np.max(np.abs(ours_returns - base_returns))),
        "mean_abs_return": float(np.mean(np.abs(ours_returns))),
    }  # fmt: skip


# ---------------------------------------------------------------------------------------------
# The model's share: achieved GFLOP/s of the TCN against a plain matmul on the same core


def model_throughput(task: str = "pendulum_xy", condition: str = "return_model", calls: int = 20, repeats: int = 3,
                     predict_episodes: int = 40, seed: int = 0) -> dict:  # fmt: skip
    """GFLOP/s of the return model's training step and prediction, beside torch.matmul's.

    The model is the condition's (`return_model.make`, the run's config), its buffer filled with
    256 pairs of real episodes (one rollout of `predict_episodes` random policies, labelled by their
    true returns). Training step: `ReturnModel.train_round` (a minibatch of train.batch_size pairs
    per member, both sides in one forward, backward, Adam) timed over `calls` steps; prediction:
    `ReturnModel.predict` on the `predict_episodes` episodes (no grad), `calls` times. The fastest
    of `repeats` is kept. FLOPs of one call: the net's useful ones (`tcn_flops`; the tests check
    the count against FlopCounterMode on the straightforward conv1d net). The matmul reference
    runs GEMMs of the same total FLOPs in the im2col shape of the blocks' convolutions
    (M = episodes x T, K = channels x kernel size, N = channels), and one 1024^3 GEMM."""
    import numpy as np
    import torch
    from pbrl import return_model
    from pbrl import rng as rngs
    from pbrl.policy import PolicySpec, init_population
    from pbrl.rollout import rollout
    from pbrl.tasks import make_vec, task_env

    cfg = compose(task, condition, EPISODES_PER_GENERATION, seed)
    torch.set_num_threads(cfg.threads)
    te = task_env(cfg.task)
    streams = rngs.streams(seed)
    model = return_model.make(cfg, te.obs_dim, te.act_dim, te.steps, streams)
    spec = PolicySpec(te.obs_dim, te.act_dim, cfg.history, tuple(cfg.task.hidden))
    n = predict_episodes
    env = make_vec(cfg.task, n)
    eps = rollout(env, spec, init_population(spec, n, streams["policy_init"]), rngs.reset_seeds(streams["train_seeds"], n), te.steps)
    env.close()
    features, lengths = eps.features(model.input)  # (n, T', C): T' = T + 1 with the paper's input
    steps = features.shape[1]  # the steps the TCN reads
    pick = np.random.default_rng(seed)
    a, b = pick.integers(0, n, 256), pick.integers(0, n, 256)
    ra, rb = eps.returns[a], eps.returns[b]
    model.add(features[a], features[b], np.where(ra > rb, 1.0, np.where(ra < rb, 0.0, 0.5)), lengths[a], lengths[b])
    train_rng = np.random.default_rng(seed + 1)

    def train() -> None:
        model.train_round(1, train_rng, 0)

    def predict() -> None:
        model.predict(eps, 0)

    tcn = model.spec
    episodes = {"train": 2 * cfg.train.batch_size * model.members, "predict": n}
    out = {"task": task, "condition": condition, "members": model.members, "steps": steps, "model_input": model.input,
           "tcn": {"in_channels": tcn.in_channels, "channels": tcn.channels, "levels": tcn.levels, "kernel_size": tcn.kernel_size}}  # fmt: skip
    for name, call in (("train", train), ("predict", predict)):
        call()  # warm-up: first-call costs (oneDNN primitives) stay out
        flops = tcn_flops(tcn, episodes[name], steps, train=name == "train")
        best = math.inf
        for _ in range(repeats):
            t0 = time.perf_counter()
            for _ in range(calls):
                call()
            best = min(best, (time.perf_counter() - t0) / calls)
        m, k, nn = episodes[name] * steps, tcn.channels * tcn.kernel_size, tcn.channels
        gemm = matmul_gflops(m, k, nn, flops, repeats)
        out[name] = {
            "episodes": episodes[name], "flops": flops, "ms": 1e3 * best, "gflops": flops / best / 1e9,
            "gemm_shape": [m, k, nn], "gemm_gflops": gemm, "ms_at_gemm_rate": 1e3 * flops / (gemm * 1e9),
            "gap": gemm / (flops / best / 1e9),
        }  # fmt: skip
    out["large_gemm_gflops"] = matmul_gflops(1024, 1024, 1024, 2 * 1024**3, repeats)
    return out


def tcn_flops(tcn, episodes: int, steps: int, train: bool) -> int:
    """The useful FLOPs (2 per multiply-add) of the TCN's convolutions, 1x1 downsample and head over
    `episodes` episodes of `steps` steps; train: the forward, then the weight gradients (as much
    again) and the input gradients of every layer except the two that read the net's input."""
    c_in, c, k = tcn.in_channels, tcn.channels, tcn.kernel_size
    first = 2 * c_in * k * c + (2 * c_in * c if c_in != c else 0)  # level 0's first conv and its downsample
    per_step = first + 2 * c * k * c + (tcn.levels - 1) * 2 * (2 * c * k * c) + 2 * c  # + the other convs + the head
    return episodes * steps * (3 * per_step - first if train else per_step)


def matmul_gflops(m: int, k: int, n: int, flops: float, repeats: int = 3) -> float:
    """GFLOP/s of torch.matmul (one thread, float32) on (m, k) @ (k, n), repeated until the product
    of 2mkn and the repeats reaches `flops`; the fastest of `repeats` timings."""
    import torch

    torch.set_num_threads(1)
    gen = torch.Generator().manual_seed(0)
    x, w = torch.randn(m, k, generator=gen), torch.randn(k, n, generator=gen)
    out = torch.empty(m, n)
    reps = max(1, round(flops / (2 * m * k * n)))
    torch.matmul(x, w, out=out)
    best = math.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(reps):
            torch.matmul(x, w, out=out)
        best = min(best, time.perf_counter() - t0)
    return 2 * m * k * n * reps / best / 1e9


# ---------------------------------------------------------------------------------------------
# How cost grows: population size and episode length


SCALING_POINTS = ((16, 200), (64, 200), (256, 200), (16, 500), (16, 1000), (256, 1000))  # (parents P, steps T)
SCALING_CONDITIONS = ("true_return", "return_model")


def scaling(points=SCALING_POINTS, conditions=SCALING_CONDITIONS, generations: int = 8, task: str = "pendulum_xy") -> dict:
    """Marginal ms per generation at each (P, T): (wall of a (1 + n)-generation run - wall of a
    1-generation run) / n, so set-up, first-call costs and the final log and artifacts drop out."""
    rows = []
    for condition in conditions:
        for population, steps in points:
            one = timed_run(task, condition, 1, population=population, steps=steps)
            more = timed_run(task, condition, 1 + generations, population=population, steps=steps)
            ms = 1e3 * (more["wall_s"] - one["wall_s"]) / generations
            cpu_ms = 1e3 * (more["cpu_s"] - one["cpu_s"]) / generations  # what another process's use of the core does not inflate
            train_steps = 2 * population * steps
            rows.append({
                "task": task, "condition": condition, "population": population, "children": population, "steps": steps,
                "generations": generations, "train_episodes_per_generation": 2 * population, "eval_episodes_per_generation": more["eval_episodes"] // more["generations"],
                "ms_per_generation": ms, "cpu_ms_per_generation": cpu_ms, "us_per_train_episode_step": 1e3 * ms / train_steps,
                "fixed_ms": 1e3 * one["wall_s"] - ms, "preferences_per_generation": more["preferences_per_generation"],
            })  # fmt: skip
            r = rows[-1]
            print(f"scaling {condition:12s} P={population:4d} T={steps:5d}  {ms:8.1f} ms/gen  {r['us_per_train_episode_step']:6.3f} us/episode-step  "
                  f"{r['preferences_per_generation']:.1f} prefs/gen", flush=True)  # fmt: skip
    return {"task": task, "generations": generations, "rows": rows}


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


def peak_memory(task: str, condition: str, budgets: tuple[int, ...], root: Path | None = None) -> dict:
    """One fresh process per budget, with pbrl, pipelines and conf/ from root (default `CODE_ROOT`)."""
    root = Path(root or CODE_ROOT)
    runs = []
    for episodes in budgets:
        out = subprocess.run(_stub_command(root, "--child-run", task, condition, str(episodes)),
                             cwd=root, capture_output=True, text=True)  # fmt: skip
        if out.returncode != 0:
            raise RuntimeError(f"memory run ({root}) failed:\n{out.stderr[-3000:]}")
        r = json.loads(out.stdout.strip().splitlines()[-1])
        runs.append({k: r[k] for k in ("train_episodes", "generations", "preferences", "max_rss_mb", "rss_end_mb", "wall_s")})
    growth = runs[-1]["max_rss_mb"] - runs[0]["max_rss_mb"]
    return {"task": task, "condition": condition, "runs": runs, "growth_mb": growth}


# ---------------------------------------------------------------------------------------------
# Before the speed work: the same measuring code in a worker with the old tree first on sys.path

# Run as `python -c _STUB ROOT THIS_FILE ARGS...`: ROOT first on sys.path, this file loaded by path
# (the measuring code of the current checkout, whichever tree ROOT is), then its main(ARGS).
_STUB = """
import importlib.util, sys
from pathlib import Path
root, path = sys.argv[1], sys.argv[2]
sys.path.insert(0, root)
spec = importlib.util.spec_from_file_location("pbrl_bench_speed", path)
module = importlib.util.module_from_spec(spec)
sys.modules[spec.name] = module
spec.loader.exec_module(module)
module.CODE_ROOT = Path(root)
sys.exit(module.main(sys.argv[3:]))
"""


def _stub_command(root: Path, *args: str) -> list[str]:
    return [sys.executable, "-c", _STUB, str(root), str(Path(__file__).resolve()), *args]


@contextlib.contextmanager
def old_tree(rev: str):
    """A temporary directory holding pbrl/, pipelines/ and conf/ as at commit `rev` (git archive:
    read-only, nothing in the repository changes); removed on the way out, also on error.
    Yields (directory, the commit's short id and subject)."""
    git = ["git", "-C", str(ROOT)]
    commit = resolve_commit(rev)
    subject = subprocess.run([*git, "log", "-1", "--format=%s", commit], capture_output=True, text=True, check=True).stdout.strip()
    tar = subprocess.run([*git, "archive", "--format=tar", commit, "pbrl", "pipelines", "conf"], capture_output=True, check=True).stdout
    with tempfile.TemporaryDirectory(prefix=f"pbrl-before-{commit}-") as tmp:
        with tarfile.open(fileobj=io.BytesIO(tar)) as archive:
            archive.extractall(tmp, filter="data")
        yield Path(tmp), f"{commit} {subject}"


def resolve_commit(rev: str) -> str:
    """The short id of commit `rev` of this checkout; SystemExit if there is none."""
    found = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--verify", "--short", f"{rev}^{{commit}}"], capture_output=True, text=True)
    if found.returncode != 0:
        raise SystemExit(f"--before {rev}: not a commit of {ROOT} ({found.stderr.strip()})")
    return found.stdout.strip()


MEASURES = {}  # name -> function, filled below: what a worker may be asked to run


def info() -> dict:
    """Where this process's pbrl, pipelines and conf/ come from."""
    import pbrl
    import pipelines

    return {"pbrl": pbrl.__file__, "pipelines": pipelines.__file__, "conf": str(Path(CODE_ROOT) / "conf")}


def warm_up(tasks: list[str]) -> dict:
    """Imports and first-call costs, out of the timings that follow."""
    for task in tasks:
        timed_run(task, "return_model", 1)
        timed_run(task, "true_return", 1)
    return {}


def measure(job: dict):
    """Run one job {"fn": name in MEASURES, "kwargs": {...}}; its JSON-able result."""
    return MEASURES[job["fn"]](**job.get("kwargs", {}))


def _jsonable(x):
    if hasattr(x, "tolist"):
        return x.tolist()
    if isinstance(x, Path):
        return str(x)
    return float(x) if isinstance(x, (int, float)) else str(x)


def serve() -> int:
    """The worker's loop: one JSON job per line on stdin, one JSON line {"result"} or {"error"} back
    on stdout (anything else printed goes to stderr)."""
    out = os.fdopen(os.dup(1), "w")
    os.dup2(2, 1)
    for line in sys.stdin:
        try:
            reply = {"result": measure(json.loads(line))}
        except Exception:  # the traceback goes back to the caller
            reply = {"error": traceback.format_exc()}
        out.write(json.dumps(reply, default=_jsonable) + "\n")
        out.flush()
    return 0


class Worker:
    """A process that runs `measure` on jobs, with pbrl, pipelines and conf/ from `root`."""

    def __init__(self, root: Path, label: str):
        self.label, self.root = label, Path(root)
        self._stderr = tempfile.TemporaryFile(mode="w+")
        self._proc = subprocess.Popen(_stub_command(self.root, "--serve"), cwd=self.root, stdin=subprocess.PIPE,
                                      stdout=subprocess.PIPE, stderr=self._stderr, text=True)  # fmt: skip

    def __call__(self, fn: str, **kwargs):
        self._proc.stdin.write(json.dumps({"fn": fn, "kwargs": kwargs}) + "\n")
        self._proc.stdin.flush()
        line = self._proc.stdout.readline()
        if not line:
            raise RuntimeError(f"the {self.label} worker ({self.root}) exited:\n{self._stderr_tail()}")
        reply = json.loads(line)
        if "error" in reply:
            raise RuntimeError(f"the {self.label} worker ({self.root}) failed on {fn}:\n{reply['error']}")
        return reply["result"]

    def _stderr_tail(self) -> str:
        self._stderr.seek(0)
        return self._stderr.read()[-3000:]

    def close(self) -> None:
        with contextlib.suppress(OSError):
            self._proc.stdin.close()
        try:
            self._proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            self._proc.kill()
            self._proc.wait()
        self._stderr.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def interleaved(workers: dict, jobs: dict, rounds: int, step_loop_repeats: int = 1, step_loop_side: str = "after") -> dict:
    """Every job on every side, `rounds` times: sides in order, then in reverse, and so on (so
    drift of the machine hits both); each (job, side)'s results in a list. Plus `step_loop_repeats`
    step-loop generations per round on `step_loop_side`."""
    sides = list(workers)
    out = {name: {side: [] for side in sides} for name in jobs}
    out["step_loop"] = {step_loop_side: []}
    for r in range(rounds):
        order = sides if r % 2 == 0 else sides[::-1]
        for name, (fn, kwargs) in jobs.items():
            for side in order:
                out[name][side].append(workers[side](fn, **kwargs))
        if step_loop_repeats:
            out["step_loop"][step_loop_side] += workers[step_loop_side]("step_loop", repeats=step_loop_repeats)["s"]
        print(f"targets: round {r + 1} of {rounds} done", flush=True)
    return out


def fastest_run(runs: list[dict]) -> dict:
    return min(runs, key=lambda r: r["wall_s"])


def fastest_model(results: list[dict]) -> dict:
    """Per pass, the fastest call of several model_throughput results (and its GEMM reference)."""
    best = dict(results[0])
    for name in ("train", "predict"):
        best[name] = min((r[name] for r in results), key=lambda x: x["ms"])
    best["large_gemm_gflops"] = max(r["large_gemm_gflops"] for r in results)
    return best


# ---------------------------------------------------------------------------------------------
# Targets (issue 14)

TARGET_JOBS = (  # (key, task, condition) of the generation timings
    ("true_return_generation", "pendulum_xy", "true_return"),
    ("return_model_generation", "pendulum_xy", "return_model"),
    ("reward_model_generation", "pendulum_xy", "reward_model"),
    ("copy_memory_return_model", "copy_memory", "return_model"),
)
MODEL_JOBS = (("pendulum_xy", "return_model"), ("pendulum_xy", "reward_model"))
GOALS = {  # key -> (comparison, goal)
    "true_return_generation": (">=", 100.0), "return_model_generation": (">=", 14.0), "reward_model_generation": (">=", 14.0),
    "copy_memory_return_model": ("<=", 20.0), "logging": ("<=", 5.0), "memory": ("<=", 5.0),
}  # fmt: skip


def target_rows(measured: dict) -> list[dict]:
    """The targets table from the measurements: {"step_loop_ms": float, "runs": {key: {side: timed_run
    result}}, "logging": {side: [logging_overhead result]}, "memory": {side: [peak_memory result]},
    "model": {side: [model_throughput result]}}, sides "after" and, optionally, "before". A row:
    target, unit, value, goal, met (None: a report without a goal), before, detail."""

    def row(target, key, unit, values: dict, detail: str) -> dict:
        op, goal = GOALS[key] if key in GOALS else (None, None)
        value = values.get("after")
        met = None if op is None or value is None else (value >= goal if op == ">=" else value <= goal)
        return {"target": target, "key": key, "unit": unit, "value": value, "goal": f"{op} {goal:g}" if op else "",
                "met": met, "before": values.get("before"), "detail": detail}  # fmt: skip

    rows, step_ms = [], measured.get("step_loop_ms")
    for key, task, condition in TARGET_JOBS:
        sides = measured["runs"].get(key)
        if not sides:
            continue
        ms = {side: r["ms_per_generation"] for side, r in sides.items()}
        if key == "copy_memory_return_model":
            values = {side: r["s_per_100k_train_episodes"] for side, r in sides.items()}
            detail = ", ".join(f"{side} {r['ms_per_generation']:.2f} ms (CPU {r['cpu_ms_per_generation']:.2f}) per generation" for side, r in sides.items())
            rows.append(row("Copy Memory return model, s per 100k training episodes", key, "s", values, detail))
            continue
        values = {side: step_ms / m for side, m in ms.items()}
        detail = f"step loop {step_ms:.0f} ms; pbrl " + ", ".join(
            f"{side} {m:.2f} ms (CPU {sides[side]['cpu_ms_per_generation']:.2f})" for side, m in ms.items()) + " per generation"
        label = {"true_return": "true-return", "return_model": "return-model", "reward_model": "reward-model"}[condition]
        rows.append(row(f"Pendulum-xy {label} generation vs the step loop", key, "x", values, detail))
    for after in (measured.get("logging") or {}).get("after", []):
        task = after["task"]
        by_side = {side: next(o for o in res if o["task"] == task) for side, res in measured["logging"].items()}
        values = {side: o["overhead_inside_log_pct"] for side, o in by_side.items()}
        detail = ", ".join(f"{side} on/off {o['overhead_pct']:+.1f} % wall" for side, o in by_side.items())
        rows.append(row(f"logging overhead, {task} return model", "logging", "%", values, detail))
    for mem in (measured.get("memory") or {}).get("after", []):
        task = mem["task"]
        by_side = {side: next(m for m in res if m["task"] == task) for side, res in measured["memory"].items()}
        values = {side: 100 * m["growth_mb"] / m["runs"][0]["max_rss_mb"] for side, m in by_side.items()}
        detail = "; ".join(f"{side} " + " -> ".join(f"{r['max_rss_mb']:.0f} MB at {r['train_episodes']}" for r in m["runs"]) for side, m in by_side.items())
        rows.append(row(f"peak RSS growth, {task} return model (% of the smaller budget's)", "memory", "%", values, detail))
    for task, condition in MODEL_JOBS:
        sides = (measured.get("model") or {}).get(f"{task}/{condition}")
        if not sides:
            continue
        for name, what in (("train", "training step"), ("predict", "prediction")):
            values = {side: r[name]["gflops"] for side, r in sides.items()}
            a = sides["after"]
            m, k, n = a[name]["gemm_shape"]
            detail = (f"{a[name]['flops'] / 1e9:.3f} GFLOP in {a[name]['ms']:.2f} ms; matmul {m}x{k}x{n} {a[name]['gemm_gflops']:.1f} GFLOP/s "
                      f"({a[name]['ms_at_gemm_rate']:.2f} ms), gap {a[name]['gap']:.1f}x; 1024^3 GEMM {a['large_gemm_gflops']:.1f} GFLOP/s")  # fmt: skip
            rows.append(row(f"{task} {condition.replace('_', ' ')} TCN {what}, GFLOP/s", f"model_{name}", "GFLOP/s", values, detail))
    return rows


def projected_grid(runs: list[dict], seeds: int = 8, cores: int = 2, episodes: int = PER_100K) -> dict | None:
    """The full grid's wall time from the runs table's seconds per 100k: every task x condition
    present, `seeds` runs each, spread over `cores` with no slowdown from sharing. A projection."""
    if not runs:
        return None
    total = sum(r["s_per_100k_train_episodes"] * episodes / PER_100K for r in runs) * seeds
    return {"runs": len(runs) * seeds, "seeds": seeds, "cores": cores, "episodes_per_run": episodes,
            "cpu_s": total, "wall_s": total / cores, "from": sorted({f"{r['task']}/{r['condition']}" for r in runs})}  # fmt: skip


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
        *targets_markdown(result),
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
        f"{_schedule(result['runs'])}.",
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
    lines += scaling_markdown(result.get("scaling"))
    grid = result.get("projection")
    if grid:
        lines += ["", f"PROJECTION, not a measurement: the full grid ({grid['runs']} runs = {len(grid['from'])} task x condition x "
                      f"{grid['seeds']} seeds, {grid['episodes_per_run']} training episodes each) from the runs table's seconds per 100k: "
                      f"{grid['cpu_s'] / 60:.1f} core-minutes, {grid['wall_s'] / 60:.1f} minutes on {grid['cores']} cores if two runs at once "
                      "cost what one costs alone (the grid's wall time is measured separately)."]  # fmt: skip
    return "\n".join(lines) + "\n"


def _fmt(x, unit: str) -> str:
    if x is None:
        return "–"
    return f"{x:.1f}x" if unit == "x" else f"{x:.1f} {unit}" if unit in ("s", "%") else f"{x:.2f}"


def targets_markdown(result: dict) -> list[str]:
    rows = result.get("targets")
    if not rows:
        return []
    before = result.get("before") or {}
    head = f"before ({before['commit'].split()[0]})" if before else "before"
    lines = [f"Targets (issue 14): this checkout, and before the speed work ({'commit ' + before['commit'] if before else 'not measured: --before none'}), "
             "measured side by side in this call:", "",
             f"| target | measured | goal | met | {head} | detail |", "| --- | ---: | --- | --- | ---: | --- |"]  # fmt: skip
    for r in rows:
        met = "–" if r["met"] is None else "yes" if r["met"] else "**no**"
        lines.append(f"| {r['target']} | {_fmt(r['value'], r['unit'])} | {r['goal'] or 'report'} | {met} | {_fmt(r['before'], r['unit'])} | {r['detail']} |")
    t = result.get("targets_setup", {})
    gens = ", ".join(f"{task} {g}" for task, g in t.get("generations", {}).items())
    lines += ["", f"Generation timings: the fastest of {t.get('rounds', '?')} interleaved round(s) per side, runs of {gens} generations "
                  "(32 training + 8 eval episodes each, logging on); the step loop is one Pendulum-v1 gymnasium generation of 32 episodes "
                  f"(one env.step and one torch MLP forward per step), the fastest of {t.get('step_loop_per_round', 1)} per round. Logging: time inside RunLog's methods over the "
                  "rest of the return-model run. Memory: peak RSS growth between the two budgets. GFLOP/s: the net's useful FLOPs (forward + backward, `tcn_flops`) "
                  "over wall time, against torch.matmul on GEMMs of the same FLOPs in the convolutions' im2col shape (M = episodes x T, "
                  "K = channels x kernel, N = channels) on this core.", ""]  # fmt: skip
    return lines


def scaling_markdown(scale: dict | None) -> list[str]:
    if not scale:
        return []
    lines = ["", f"How cost grows ({scale['task']}, this checkout): marginal ms per generation (a (1 + {scale['generations']})-generation run minus a "
                 "1-generation run, over " + str(scale["generations"]) + "), P parents + P children training episodes and 8 eval episodes per "
                 "generation, every episode T steps. Episode length is patched in the benchmark only (pbrl's Pendulum-xy has 200 steps).", "",
             "| condition | parents P | children | steps T | training episode-steps per generation | ms per generation | CPU ms per generation | µs per training episode-step | fixed ms per run | preferences per generation |",
             "| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |"]  # fmt: skip
    for r in scale["rows"]:
        lines.append(f"| {r['condition']} | {r['population']} | {r['children']} | {r['steps']} | {2 * r['population'] * r['steps']} | "
                     f"{r['ms_per_generation']:.1f} | {r['cpu_ms_per_generation']:.1f} | {r['us_per_train_episode_step']:.3f} | {r['fixed_ms']:.0f} | {r['preferences_per_generation']:.1f} |")  # fmt: skip
    lines += ["", "ms per generation ≈ µs per training episode-step x 2P x T / 1000 (the eval episodes and the model's training are inside it; "
                  "the training grows with T and the preferences asked, not with P)."]  # fmt: skip
    return lines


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


MEASURES.update({f.__name__: f for f in (info, warm_up, timed_run, logging_overhead, step_loop, model_throughput, peak_memory, scaling)})


class LocalWorker:
    """`Worker`'s interface in this process (results through JSON all the same)."""

    label, root = "after", ROOT

    def __call__(self, fn: str, **kwargs):
        return json.loads(json.dumps(measure({"fn": fn, "kwargs": kwargs}), default=_jsonable))

    def close(self) -> None:
        pass


def targets(args, gens: dict, result: dict, stack: contextlib.ExitStack) -> None:
    """The targets table (with "before" unless --before none) into result."""
    workers = {}
    if args.before != "none":
        tree, commit = stack.enter_context(old_tree(args.before))
        result["before"] = {"rev": args.before, "commit": commit}
        workers["before"] = stack.enter_context(Worker(tree, "before"))
        workers["after"] = stack.enter_context(Worker(CODE_ROOT, "after"))
    else:
        workers["after"] = LocalWorker()
    for side, worker in workers.items():
        where = worker("info")
        if side == "before" and not Path(where["pbrl"]).resolve().is_relative_to(Path(worker.root).resolve()):
            raise RuntimeError(f"the before worker imported pbrl from {where['pbrl']}, not from {worker.root}")
        result.setdefault("workers", {})[side] = where
        worker("warm_up", tasks=args.tasks)
    rounds = args.repeats or (1 if args.quick else 2)
    calls = 5 if args.quick else 20
    jobs = {key: ("timed_run", {"task": task, "condition": condition, "generations": gens[task]})
            for key, task, condition in TARGET_JOBS if task in args.tasks}  # fmt: skip
    jobs.update({f"{task}/{condition}": ("model_throughput", {"task": task, "condition": condition, "calls": calls, "repeats": 2})
                 for task, condition in MODEL_JOBS if task in args.tasks})  # fmt: skip
    step_loop_repeats = 0 if "pendulum_xy" not in args.tasks else 2 if args.quick else 1
    raw = interleaved(workers, jobs, rounds, step_loop_repeats)
    measured = {
        "step_loop_ms": 1e3 * min(raw["step_loop"]["after"]) if step_loop_repeats else None,
        "runs": {key: {side: fastest_run(v) for side, v in raw[key].items()} for key, *_ in TARGET_JOBS if key in raw},
        "model": {key: {side: fastest_model(v) for side, v in raw[key].items()} for key in raw if "/" in key},
        "logging": {"after": result["logging"]},
        "memory": {"after": result["memory"]} if result["memory"] else {},
    }  # fmt: skip
    if "before" in workers:
        before = workers["before"]
        measured["logging"]["before"] = []
        for task in args.tasks:
            o = before("logging_overhead", task=task, generations=max(1, gens[task] // 2), pairs=1 if args.quick else 3)
            measured["logging"]["before"].append(o)
            print(f"logging overhead {task}, before: {o['overhead_inside_log_pct']:.1f} % inside the log", flush=True)
        if result["memory"] and not args.quick:  # --quick: the old code's memory is not measured (a minute of fresh processes)
            measured["memory"]["before"] = []
            for mem in result["memory"]:
                budgets = tuple(r["train_episodes"] for r in mem["runs"])
                measured["memory"]["before"].append(peak_memory(mem["task"], mem["condition"], budgets, root=workers["before"].root))
                print(f"peak RSS {mem['task']}, before: " + ", ".join(f"{r['max_rss_mb']:.0f} MB" for r in measured["memory"]["before"][-1]["runs"]), flush=True)
    result["targets_setup"] = {"rounds": rounds, "generations": {t: gens[t] for t in args.tasks}, "model_calls": calls, "step_loop_per_round": step_loop_repeats}
    result["targets_measured"] = measured
    result["targets"] = target_rows(measured)
    for r in result["targets"]:
        met = "" if r["met"] is None else " met" if r["met"] else " NOT MET"
        print(f"target {r['target']}: {_fmt(r['value'], r['unit'])} ({r['goal'] or 'report'}{met}); before {_fmt(r['before'], r['unit'])}", flush=True)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m benchmarks.speed", description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog="See the module docstring (benchmarks/speed.py) for what each number means.",
    )  # fmt: skip
    parser.add_argument("--quick", action="store_true", help="fewer generations and repeats (2-3 minutes); numbers are rougher")
    parser.add_argument("--tasks", nargs="+", default=list(TASKS), choices=TASKS)
    parser.add_argument("--conditions", nargs="+", default=list(CONDITIONS), choices=CONDITIONS, help="conditions of the runs table")
    parser.add_argument("--generations", type=int, default=None, help="generations per run (default: pendulum_xy 200, copy_memory 600; --quick 40, 200)")
    parser.add_argument("--json", type=Path, default=ROOT / "benchmarks" / "results" / "speed.json", help="where to write the results (a .md beside it gets the table)")
    parser.add_argument("--cpus", default="1", help="'1': pin to one CPU (default); 'all': no pinning; or a CPU list like '0' or '0,1'")
    parser.add_argument("--before", default=BEFORE, metavar="REV", help=f"measure the targets also with pbrl, pipelines and conf/ of commit REV (default {BEFORE}, "
                        "the last commit before the speed work); 'none' skips it")  # fmt: skip
    parser.add_argument("--no-before", dest="before", action="store_const", const="none", help="the same as --before none")
    parser.add_argument("--repeats", type=int, default=None, help="interleaved rounds of the target timings (default 2; --quick 1)")
    parser.add_argument("--no-targets", action="store_true", help="skip the targets table (and with it the before worker)")
    parser.add_argument("--no-scaling", action="store_true", help="skip the table of cost against population size and episode length")
    parser.add_argument("--scaling-generations", type=int, default=None, help="generations of each scaling point's longer run, beyond its first (default 8; --quick 3)")
    parser.add_argument("--no-memory", action="store_true", help="skip the peak-memory subprocess runs")
    parser.add_argument("--ensembles", nargs="+", type=int, metavar="K", help="only the ensemble table: the return model's cost per generation for each K (e.g. 1 3 5), into ensemble.json/.md beside --json")
    parser.add_argument("--child-run", nargs=3, metavar=("TASK", "CONDITION", "EPISODES"), help=argparse.SUPPRESS)
    parser.add_argument("--serve", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if str(CODE_ROOT) not in sys.path:
        sys.path.insert(0, str(CODE_ROOT))

    if args.serve:
        return serve()
    if args.child_run:
        task, condition, episodes = args.child_run
        child_run(task, condition, int(episodes))
        return 0

    if args.before != "none" and not args.no_targets:
        resolve_commit(args.before)  # a wrong REV fails now, not after the runs
    if args.cpus != "all" and hasattr(os, "sched_setaffinity"):
        available = sorted(os.sched_getaffinity(0))
        cpus = {available[-1]} if args.cpus == "1" else {int(c) for c in args.cpus.split(",")}
        os.sched_setaffinity(0, cpus)  # inherited by the workers and the memory subprocesses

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
        out.write_text(json.dumps(result, indent=2, default=_jsonable) + "\n")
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
        o = logging_overhead(task, max(1, gens[task] // 2), pairs=1 if args.quick else 3)
        result["logging"].append(o)
        print(f"logging overhead {task}: {o['overhead_inside_log_pct']:.1f} % inside the log; on/off {o['overhead_pct']:+.1f} % wall", flush=True)

    result["memory"] = []
    if not args.no_memory:
        budgets = QUICK_MEMORY_EPISODES if args.quick else MEMORY_EPISODES
        for task in args.tasks:
            mem = peak_memory(task, "return_model", budgets[task])
            result["memory"].append(mem)
            print(f"peak RSS {task}: " + ", ".join(f"{r['max_rss_mb']:.0f} MB at {r['train_episodes']}" for r in mem["runs"]), flush=True)

    if not args.no_targets:
        with contextlib.ExitStack() as stack:  # the old tree and the workers go away here, also on error
            targets(args, gens, result, stack)

    if not args.no_scaling and "pendulum_xy" in args.tasks:
        n = args.scaling_generations or (3 if args.quick else 8)
        result["scaling"] = scaling(generations=n)

    result["projection"] = projected_grid(result["runs"])
    if result["projection"]:
        p = result["projection"]
        print(f"PROJECTION (not a measurement): full grid {p['runs']} runs, {p['wall_s'] / 60:.1f} min on {p['cores']} cores", flush=True)
    result["loadavg_end"] = os.getloadavg()
    result["script_wall_s"] = time.perf_counter() - t_start
    table = markdown(result)
    print()
    print(table)
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps(result, indent=2, default=_jsonable) + "\n")
    args.json.with_suffix(".md").write_text(table)
    print(f"written: {args.json} and {args.json.with_suffix('.md')} ({result['script_wall_s']:.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
