"""The task registry: which tasks exist, with their gymnasium ids, dimensions, episode lengths and
titles, and how to build them. Everything else derives from it (`pbrl.tasks` registers
the ids, `pbrl.config.validate` checks names, `analysis.figures` titles panels, `benchmarks.speed`
loops over the built-in tasks).

Two kinds of task:
- built-in (`BUILTIN`): the paper's Copy Memory and Pendulum-xy, natively batched numpy envs with a
  compiled whole-episode fast path (`pbrl.evolution.whole_episodes`); every episode has exactly `steps` steps;
- generic (`task.env_id` set, `conf/task/gym.yaml` and the presets): any registered gymnasium env,
  run through gymnasium's own vector envs; `task_env(cfg.task)` inspects it
  (`pbrl.tasks.gym_task.inspect`), and its episodes may end early (`steps` is the longest).

The built-in tasks' table itself (`BUILTIN`, `TaskEnv`) is `pbrl.config.builtin_tasks`, below
pbrl.tasks, so that the configuration checks names and sizes without importing the envs.
"""

from __future__ import annotations

import gymnasium

from pbrl.config import TaskConfig
from pbrl.config.builtin_tasks import BUILTIN, TaskEnv
from pbrl.tasks import gym_task

__all__ = ["BUILTIN", "GYM", "TASK_ENVS", "TaskEnv", "is_builtin", "make_vec", "task_env", "title"]

TASK_ENVS = BUILTIN  # the older name
GYM = "gym"  # conf/task/gym.yaml: task.env_id names any gymnasium env


def is_builtin(name: str) -> bool:
    return name in BUILTIN


def title(task: str) -> str:
    """A panel title for a task name as logs store it: the registry's, else the name itself."""
    return BUILTIN[task].title if task in BUILTIN else task


def task_env(task: TaskConfig) -> TaskEnv:
    """The TaskEnv of a task config: the registry's entry, or the inspected gymnasium env
    (raises pbrl.config.ConfigError naming the key for an env that cannot run)."""
    if not task.env_id:
        return BUILTIN[task.name]
    return gym_task.inspect(task)


def make_vec(task: TaskConfig, num_envs: int):
    """num_envs envs of the task as one gymnasium vector env: a built-in task's natively batched
    numpy env (its whole-episode fast path), else gymnasium's Sync/AsyncVectorEnv (`task.vector`)."""
    if not task.env_id:
        return gymnasium.make_vec(BUILTIN[task.name].env_id, num_envs=num_envs, vectorization_mode="vector_entry_point")
    return gym_task.make_vec(task, num_envs)
