"""Generic gymnasium tasks: inspection, bad-input errors (one line, naming the key), the wrapper."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from pbrl.config import ConfigError, TaskConfig
from pbrl.tasks import gym_task
from pbrl.tasks.gym_task import Observe, inspect, make_vec


def task(**kw) -> TaskConfig:
    return TaskConfig(name="t", **kw)


class _MultiBinaryActions(gym.Env):
    observation_space = gym.spaces.Box(-1.0, 1.0, (3,), np.float32)
    action_space = gym.spaces.MultiBinary(2)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        return np.zeros(3, np.float32), {}

    def step(self, action):
        return np.zeros(3, np.float32), 0.0, True, False, {}


if "pbrl-test/MultiBinary-v0" not in gym.registry:
    gym.register("pbrl-test/MultiBinary-v0", entry_point=_MultiBinaryActions, max_episode_steps=5)
    gym.register("pbrl-test/NoLimit-v0", entry_point="gymnasium.envs.classic_control:CartPoleEnv")


def test_inspect_reads_dimensions_lengths_and_action_kind():
    cp = inspect(task(env_id="CartPole-v1", observe=[0, 2]))
    assert (cp.steps, cp.obs_dim, cp.act_dim, cp.discrete, cp.native) == (500, 2, 2, True, False)
    mc = inspect(task(env_id="MountainCarContinuous-v0", observe=[0], max_steps=50))
    assert (mc.steps, mc.obs_dim, mc.act_dim, mc.discrete) == (50, 1, 1, False)


def _one_line(err: pytest.ExceptionInfo) -> str:
    text = str(err.value)
    assert "\n" not in text
    return text


@pytest.mark.parametrize(
    "kw,words",
    [
        (dict(env_id="CartPol-v1"), ["task.env_id='CartPol-v1'", "CartPole-v1"]),  # unknown, with a suggestion
        (dict(env_id="CartPole-v1", observe=[0, 4]), ["task.observe=[0, 4]", "[0, 4)"]),
        (dict(env_id="pbrl-test/MultiBinary-v0"), ["task.env_id=", "MultiBinary", "Box (1-D), Discrete"]),
        (dict(env_id="Blackjack-v1"), ["task.env_id='Blackjack-v1'", "observation space Tuple"]),
        (dict(env_id="pbrl-test/NoLimit-v0"), ["task.max_steps", "set task.max_steps"]),
    ],
)
def test_bad_input_is_one_line_naming_the_key(kw, words):
    with pytest.raises(ConfigError) as err:
        inspect(task(**kw))
    text = _one_line(err)
    for w in words:
        assert w in text, text


def test_missing_extra_names_what_to_install(monkeypatch):
    monkeypatch.setitem(gym_task.EXTRAS, "nosuchpkg-", ("nosuchpkg_pbrl_test", "pip install -e '.[nosuchpkg]'"))
    with pytest.raises(ConfigError) as err:
        inspect(task(env_id="nosuchpkg-Anything-v0"))
    text = _one_line(err)
    assert "task.env_id='nosuchpkg-Anything-v0'" in text and "pip install -e '.[nosuchpkg]'" in text


def test_missing_gymnasium_dependency_names_the_extra(monkeypatch):
    def missing(*args, **kwargs):
        raise gym.error.DependencyNotInstalled(
            'Box2D is not installed, you can install it by run `pip install swig` followed by `pip install "gymnasium[box2d]"`'
        )

    monkeypatch.setattr(gym_task.gym, "make", missing)
    with pytest.raises(ConfigError) as err:
        inspect(task(env_id="LunarLander-v3"))
    assert "task.env_id='LunarLander-v3'" in _one_line(err) and "'.[box2d]'" in str(err.value)


def test_observe_selects_indices_and_one_hots_discrete_observations():
    env = Observe(gym.make("CartPole-v1"), [2, 0])
    raw = gym.make("CartPole-v1")
    obs, _ = env.reset(seed=3)
    full, _ = raw.reset(seed=3)
    np.testing.assert_array_equal(obs, full[[2, 0]])
    assert obs.dtype == np.float32 and env.observation_space.shape == (2,)
    onehot = Observe(gym.make("FrozenLake-v1"), None)  # Discrete(16) observations
    x, _ = onehot.reset(seed=0)
    assert x.shape == (16,) and x.sum() == 1.0 and x[0] == 1.0  # FrozenLake starts in state 0


@pytest.mark.parametrize(
    "vector", ["sync", pytest.param("async", marks=pytest.mark.slow)]
)  # async: a process per sub-env
def test_make_vec_gives_the_single_envs_observations(vector):
    t = task(env_id="CartPole-v1", observe=[0, 2], vector=vector)
    env = make_vec(t, 3)
    try:
        obs, _ = env.reset(seed=[5, 6, 7])
        for i, s in enumerate([5, 6, 7]):
            single, _ = gym.make("CartPole-v1").reset(seed=s)
            np.testing.assert_array_equal(obs[i], single[[0, 2]])
    finally:
        env.close()
