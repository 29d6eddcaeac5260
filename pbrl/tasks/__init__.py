"""Environments of the paper (sec. 4.1), registered with gymnasium on import.

``gymnasium.make(ENV_IDS[name])`` gives a single env, ``gymnasium.make_vec(ENV_IDS[name], num_envs=N,
vectorization_mode="vector_entry_point")`` the batched numpy implementation.
"""

import importlib

import gymnasium

from pbrl.tasks.registry import BUILTIN

__all__ = ["ENV_IDS", "CopyMemoryEnv", "CopyMemoryVecEnv", "PendulumXYEnv", "PendulumXYVecEnv"]

_CLASSES = {  # imported on first use (PEP 562): the envs' modules import numba, which registration does not need
    "CopyMemoryEnv": "copy_memory",
    "CopyMemoryVecEnv": "copy_memory",
    "PendulumXYEnv": "pendulum_xy",
    "PendulumXYVecEnv": "pendulum_xy",
}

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


def __getattr__(name: str):
    if name in _CLASSES:
        return getattr(importlib.import_module(f"pbrl.tasks.{_CLASSES[name]}"), name)
    raise AttributeError(f"module 'pbrl.tasks' has no attribute {name!r}")
