"""The task registry: the one place that says which tasks exist, with their gymnasium ids,
dimensions, episode lengths and titles. Everything else derives from it (`pbrl.tasks` registers
the ids, `pbrl.config.TASKS` checks names, `analysis.figures` titles panels, `benchmarks.speed`
loops over the built-in tasks).

Two kinds of task:
- built-in (`BUILTIN`): the paper's Copy Memory and Pendulum-xy, natively batched numpy envs with a
  compiled whole-episode fast path (`pbrl.tasks.whole_episodes`); every episode has exactly `steps` steps;
- generic (`task.env_id` set, `conf/task/gym.yaml` and the presets): any registered gymnasium env,
  run through gymnasium's own vector envs; `task_env(cfg.task)` inspects it
  (`pbrl.tasks.gym_task.inspect`), and its episodes may end early (`steps` is the longest).

No gymnasium or torch import at module level: `pbrl.config` imports this.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from pbrl.config import TaskConfig


@dataclass(frozen=True)
class TaskEnv:
    env_id: str
    steps: int  # the longest episode (built-in tasks: every episode has exactly this many steps)
    obs_dim: int  # what the policy and the model see per step (after task.observe, one-hot for Discrete)
    act_dim: int  # Box: its size; Discrete: the number of actions (one logit each; logged one-hot)
    title: str = ""
    discrete: bool = False  # Discrete action space: argmax over act_dim logits
    native: bool = True  # a pbrl env with a natively batched vector entry point


BUILTIN: dict[str, TaskEnv] = {
    "copy_memory": TaskEnv("pbrl/CopyMemory-v0", steps=7, obs_dim=1, act_dim=1, title="Copy Memory"),
    "pendulum_xy": TaskEnv("pbrl/PendulumXY-v0", steps=200, obs_dim=2, act_dim=1, title="Pendulum-xy"),
}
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
    from pbrl.tasks.gym_task import inspect

    return inspect(task)


def make_vec(task: TaskConfig, num_envs: int):
    """num_envs envs of the task as one gymnasium vector env: a built-in task's natively batched
    numpy env (its whole-episode fast path), else gymnasium's Sync/AsyncVectorEnv (`task.vector`)."""
    import gymnasium as gym

    if not task.env_id:
        return gym.make_vec(BUILTIN[task.name].env_id, num_envs=num_envs, vectorization_mode="vector_entry_point")
    from pbrl.tasks.gym_task import make_vec as generic

    return generic(task, num_envs)
