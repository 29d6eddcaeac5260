"""What the training loop needs to know about each task's environment."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class TaskEnv:
    env_id: str
    steps: int  # every episode has exactly this many steps (actions)
    obs_dim: int
    act_dim: int


TASK_ENVS = {
    "copy_memory": TaskEnv("pbrl/CopyMemory-v0", steps=7, obs_dim=1, act_dim=1),
    "pendulum_xy": TaskEnv("pbrl/PendulumXY-v0", steps=200, obs_dim=2, act_dim=1),
}
