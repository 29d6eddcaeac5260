"""The built-in tasks with their gymnasium ids, dimensions, episode lengths and titles: the table the
task registry (pbrl.tasks.registry) serves and the configuration checks names and sizes against.
Here, below pbrl.tasks, so that pbrl.config needs neither gymnasium nor the envs."""

from __future__ import annotations

from dataclasses import dataclass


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
