"""Rollouts: the envs' lockstep fast path gives the numbers of the plain env.step loop."""

import gymnasium as gym
import numpy as np
import pytest

import pbrl.envs  # noqa: F401  (registers the envs)
from pbrl.policy import PolicySpec, init_population
from pbrl.rollout import rollout
from pbrl.tasks import TASK_ENVS

SPECS = {"pendulum_xy": PolicySpec(2, 1, 8, (32, 64)), "copy_memory": PolicySpec(1, 1, 4, (16, 16))}


@pytest.mark.parametrize("task", ["pendulum_xy", "copy_memory"])
@pytest.mark.parametrize("history", [None, 1])
def test_lockstep_rollout_equals_step_loop(task, history):
    env_info, spec = TASK_ENVS[task], SPECS[task]
    if history is not None:
        spec = PolicySpec(spec.obs_dim, spec.act_dim, history, spec.hidden)
    n = 12
    params = init_population(spec, n, np.random.default_rng(3))
    params *= 4  # large actions: Pendulum's clipping to [-2, 2] is exercised
    seeds = np.random.default_rng(4).integers(0, 2**31, n)
    env = gym.make_vec(env_info.env_id, num_envs=n, vectorization_mode="vector_entry_point")
    wrapped = gym.vector.VectorWrapper(gym.make_vec(env_info.env_id, num_envs=n, vectorization_mode="vector_entry_point"))
    for _ in range(2):  # twice: the second episode starts after the first one's autoreset state
        fast = rollout(env, spec, params, seeds, env_info.steps)
        slow = rollout(wrapped, spec, params, seeds, env_info.steps)  # a wrapper: the generic env.step path
        for name in ("obs", "actions", "rewards", "seeds"):
            np.testing.assert_array_equal(getattr(fast, name), getattr(slow, name), err_msg=name)
        assert fast.obs.dtype == fast.actions.dtype == fast.rewards.dtype == np.float32
    if task == "pendulum_xy":
        assert np.abs(fast.actions).max() == 2.0
