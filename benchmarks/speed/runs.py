"""Timed runs through `pbrl.loop.run`: the runs table, the logging overhead, the episode-length patch."""

from __future__ import annotations

import contextlib
import dataclasses
import tempfile
import time
from pathlib import Path
from unittest import mock

from benchmarks.speed.common import EPISODES_PER_GENERATION, PER_100K, ROOT


def compose(task: str, condition: str, episodes: int, seed: int = 0, extra: tuple[str, ...] = ()):
    """The RunConfig that `python -m pipelines.train task=... condition=... budget.episodes=...` runs."""
    from hydra import compose as hydra_compose
    from hydra import initialize_config_dir

    from pipelines.config_store import register
    from pipelines.train import to_run_config

    register()
    overrides = [
        f"task={task}",
        f"condition={condition}",
        f"budget.episodes={episodes}",
        f"seed={seed}",
        "log.progress=false",
        *extra,
    ]
    with initialize_config_dir(version_base="1.3", config_dir=str(ROOT / "conf")):
        return to_run_config(hydra_compose(config_name="train", overrides=overrides))


class NullRunLog:
    """RunLog's interface, writing nothing: `pbrl.loop.run` with logging off."""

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


def timed_run(
    task: str,
    condition: str,
    generations: int,
    logging: bool = True,
    seed: int = 0,
    extra: tuple[str, ...] = (),
    population: int | None = None,
    steps: int | None = None,
) -> dict:
    """One run of `generations` generations in a fresh job directory; wall and CPU seconds, and the
    wall seconds spent inside the log's methods. population P: P parents and P children
    (`task.population=P task.children=P`) instead of the task's; steps: every episode this long
    (`episode_length`, Pendulum-xy only) instead of the task's."""
    import pbrl.loop
    import pbrl.supervisor

    per_generation = EPISODES_PER_GENERATION if population is None else 2 * population
    if population is not None:
        extra = (*extra, f"task.population={population}", f"task.children={population}")
    cfg = compose(task, condition, generations * per_generation, seed, extra)
    log_class = _timed_run_log() if logging else NullRunLog
    with (
        tempfile.TemporaryDirectory(prefix="pbrl-bench-") as tmp,
        mock.patch.object(pbrl.supervisor, "RunLog", log_class),
        episode_length(task, steps),
    ):
        job = Path(tmp) / "job"
        wall0, cpu0 = time.perf_counter(), time.process_time()
        summary = pbrl.loop.run(cfg, job)
        wall, cpu = time.perf_counter() - wall0, time.process_time() - cpu0
        log_bytes = (job / "log.mcap").stat().st_size if logging else 0
    logged = summary.episodes + summary.eval_episodes
    return {
        "task": task,
        "condition": condition,
        "logging": logging,
        "generations": summary.generations,
        "train_episodes": summary.episodes,
        "eval_episodes": summary.eval_episodes,
        "preferences": summary.preferences,
        "wall_s": wall,
        "cpu_s": cpu,
        "generations_per_s": summary.generations / wall,
        "ms_per_generation": 1e3 * wall / summary.generations,
        "cpu_ms_per_generation": 1e3 * cpu / summary.generations,
        "s_per_100k_train_episodes": wall * PER_100K / summary.episodes,
        "cpu_s_per_100k_train_episodes": cpu * PER_100K / summary.episodes,
        "log_bytes": log_bytes,
        "log_bytes_per_episode": log_bytes / logged if logging else None,
        "log_s": log_class.seconds if logging else 0.0,
        "log_share_pct": 100 * log_class.seconds / wall if logging else 0.0,
        "preferences_per_generation": summary.preferences / summary.generations,
        "population": cfg.task.population,
        "children": cfg.task.children,
        "steps": steps,
        # the training schedule decides how many TCN steps a generation costs
        "train": {k: v for k, v in vars(cfg.train).items()},
    }


@contextlib.contextmanager
def episode_length(task: str, steps: int | None):
    """Inside it, every episode of the built-in task has `steps` steps (None: unchanged), for the
    benchmark only: the task registry's entry (`pbrl.tasks.registry.BUILTIN`, which `task_env` reads) gets
    a `dataclasses.replace`d TaskEnv, and `make_vec` (in pbrl.tasks.registry and where it was imported by
    name, pbrl.supervisor) builds `PendulumXYVecEnv(num_envs, max_episode_steps=steps)`."""
    if steps is None:
        yield
        return
    if task != "pendulum_xy":
        raise ValueError(f"episode length is patched for pendulum_xy only, not {task!r}")
    import pbrl.supervisor
    import pbrl.tasks.registry
    from pbrl.tasks.pendulum_xy import PendulumXYVecEnv

    patched = dataclasses.replace(pbrl.tasks.registry.BUILTIN[task], steps=steps)
    original_make_vec, original_task_env = pbrl.tasks.registry.make_vec, pbrl.tasks.registry.task_env

    def ours(task_cfg) -> bool:
        return task_cfg.name == task and not getattr(task_cfg, "env_id", "")

    def make_vec(task_cfg, num_envs: int):
        return (
            PendulumXYVecEnv(num_envs, max_episode_steps=steps)
            if ours(task_cfg)
            else original_make_vec(task_cfg, num_envs)
        )

    def task_env(task_cfg):
        return patched if ours(task_cfg) else original_task_env(task_cfg)

    with contextlib.ExitStack() as stack:
        stack.enter_context(mock.patch.dict(pbrl.tasks.registry.BUILTIN, {task: patched}))
        for module in (pbrl.tasks.registry, pbrl.supervisor):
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
        "task": task,
        "generations": generations,
        "pairs": pairs,
        # time inside RunLog's methods over the time outside them, in the logging-on runs: the
        # direct measure, immune to the machine's speed drifting between the on and off runs
        "overhead_inside_log_pct": 100 * inside,
        "wall_s_on": [r["wall_s"] for r in on],
        "wall_s_off": [r["wall_s"] for r in off],
        "cpu_s_on": [r["cpu_s"] for r in on],
        "cpu_s_off": [r["cpu_s"] for r in off],
        "overhead_pct": 100 * (best_on - best_off) / best_off,
        "cpu_overhead_pct": 100 * (cpu_on - cpu_off) / cpu_off,
        "log_bytes_per_episode": on[0]["log_bytes_per_episode"],
    }
