"""Environments of the paper (sec. 4.1), registered with gymnasium on import.

``gymnasium.make(ENV_IDS[name])`` gives a single env, ``gymnasium.make_vec(ENV_IDS[name], num_envs=N,
vectorization_mode="vector_entry_point")`` the batched numpy implementation.
"""

import gymnasium

from pbrl.tasks.copy_memory import CopyMemoryEnv, CopyMemoryVecEnv
from pbrl.tasks.pendulum_xy import PendulumXYEnv, PendulumXYVecEnv
from pbrl.tasks.registry import BUILTIN

__all__ = ["ENV_IDS", "CopyMemoryEnv", "CopyMemoryVecEnv", "PendulumXYEnv", "PendulumXYVecEnv"]

ENV_IDS = {name: task.env_id for name, task in BUILTIN.items()}  # from the task registry (pbrl/tasks/registry.py)

if ENV_IDS["copy_memory"] not in gymnasium.registry:
    gymnasium.register(
        id=ENV_IDS["copy_memory"],
        entry_point="pbrl.tasks.copy_memory:CopyMemoryEnv",
        vector_entry_point="pbrl.tasks.copy_memory:CopyMemoryVecEnv",
    )
if ENV_IDS["pendulum_xy"] not in gymnasium.registry:
    gymnasium.register(
        id=ENV_IDS["pendulum_xy"],
        entry_point="pbrl.tasks.pendulum_xy:PendulumXYEnv",
        vector_entry_point="pbrl.tasks.pendulum_xy:PendulumXYVecEnv",
        max_episode_steps=BUILTIN["pendulum_xy"].steps,
    )
