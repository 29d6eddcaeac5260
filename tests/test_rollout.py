"""Rollouts: the envs' lockstep fast path gives the numbers of the plain env.step loop."""

import gymnasium as gym
import numpy as np
import pytest

import pbrl.tasks  # noqa: F401  (registers the envs)
from pbrl.evolution.policy import PolicySpec, init_population
from pbrl.evolution.rollout import rollout
from pbrl.tasks.registry import TASK_ENVS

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
    wrapped = gym.vector.VectorWrapper(
        gym.make_vec(env_info.env_id, num_envs=n, vectorization_mode="vector_entry_point")
    )
    for _ in range(2):  # twice: the second episode starts after the first one's autoreset state
        fast = rollout(env, spec, params, seeds, env_info.steps)
        slow = rollout(wrapped, spec, params, seeds, env_info.steps)  # a wrapper: the generic env.step path
        for name in ("obs", "actions", "rewards", "seeds"):
            np.testing.assert_array_equal(getattr(fast, name), getattr(slow, name), err_msg=name)
        assert fast.obs.dtype == fast.actions.dtype == fast.rewards.dtype == np.float32
    if task == "pendulum_xy":
        assert np.abs(fast.actions).max() == 2.0


def test_generic_path_on_pendulum_v1_equals_the_native_pendulum_xy():
    # Pendulum-v1 through task=gym with observe [cos, sin] is Pendulum-xy: same numbers bit for bit.
    from pbrl.config import TaskConfig
    from pbrl.tasks.gym_task import make_vec

    spec, n = SPECS["pendulum_xy"], 6
    params = init_population(spec, n, np.random.default_rng(5)) * 4
    seeds = np.random.default_rng(6).integers(0, 2**31, n)
    generic = rollout(make_vec(TaskConfig(name="p", env_id="Pendulum-v1", observe=[0, 1]), n), spec, params, seeds, 200)
    native = rollout(
        gym.make_vec(TASK_ENVS["pendulum_xy"].env_id, num_envs=n, vectorization_mode="vector_entry_point"),
        spec,
        params,
        seeds,
        200,
    )
    for name in ("obs", "actions", "rewards", "lengths"):
        np.testing.assert_array_equal(getattr(generic, name), getattr(native, name), err_msg=name)


def test_discrete_early_termination_matches_a_single_env_loop():
    # CartPole (positions only): argmax actions, one-hot in the episodes, each episode stops at its
    # own termination; checked against one plain gymnasium env per episode.
    from pbrl.config import TaskConfig
    from pbrl.evolution.policy import forward
    from pbrl.tasks.gym_task import make_vec

    spec, n, steps = PolicySpec(2, 2, 3, (8,)), 10, 60
    params = init_population(spec, n, np.random.default_rng(7)) * 3
    seeds = np.arange(n) + 100
    eps = rollout(
        make_vec(TaskConfig(name="c", env_id="CartPole-v1", observe=[0, 2], max_steps=steps), n),
        spec,
        params,
        seeds,
        steps,
    )
    assert eps.lengths.min() < eps.lengths.max() <= steps  # episodes of different lengths
    for i in range(n):
        env = gym.make("CartPole-v1", max_episode_steps=steps)
        obs, _ = env.reset(seed=int(seeds[i]))
        window = np.zeros((spec.history, 2), np.float32)
        obs_seen, acts, rews = [], [], []
        for _ in range(steps):
            window = np.roll(window, -1, axis=0)
            window[-1] = obs[[0, 2]]
            obs_seen.append(window[-1].copy())
            a = int(np.argmax(forward(spec, params[i : i + 1], window.reshape(1, -1))[0]))
            acts.append(np.eye(2, dtype=np.float32)[a])
            obs, r, term, trunc, _ = env.step(a)
            rews.append(r)
            if term or trunc:
                break
        length = len(rews)
        assert eps.lengths[i] == length
        np.testing.assert_array_equal(eps.obs[i, :length], np.array(obs_seen))
        np.testing.assert_array_equal(eps.actions[i, :length], np.array(acts))
        np.testing.assert_array_equal(eps.rewards[i, :length], np.array(rews, np.float32))
        assert not eps.obs[i, length:].any() and not eps.actions[i, length:].any() and not eps.rewards[i, length:].any()
        assert eps.returns[i] == length  # CartPole: +1 per step
