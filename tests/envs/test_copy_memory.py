"""Copy Memory (paper eq. 3 and 4): hand-computed rewards, env checker, batched == single."""

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import pbrl  # noqa: F401  (registers the envs)
from pbrl.evolution.policy import BatchForward, PolicySpec, init_population
from pbrl.tasks import ENV_IDS, CopyMemoryEnv, CopyMemoryVecEnv

ID = ENV_IDS["copy_memory"]
SEED = 123


def _expected_obs(seed: int) -> np.ndarray:
    """O_0..O_3 as the agent sees them, (4,) float32."""
    return np.random.default_rng(seed).uniform(0, 1, size=4).astype(np.float32)


def _play(actions: np.ndarray, seed: int = SEED) -> tuple[list[np.ndarray], list[float], list[bool]]:
    env = gymnasium.make(ID)
    obs, _ = env.reset(seed=seed)
    observations, rewards, terminated = [obs], [], []
    for a in actions:
        obs, r, term, trunc, _ = env.step(np.array([a]))
        assert trunc is False
        observations.append(obs)
        rewards.append(r)
        terminated.append(term)
    return observations, rewards, terminated


def test_observations_and_episode_length() -> None:
    o = _expected_obs(SEED)
    observations, rewards, terminated = _play(np.zeros(7))
    assert all(ob.shape == (1,) and ob.dtype == np.float32 for ob in observations)
    np.testing.assert_array_equal(np.concatenate(observations[:4]), o)
    np.testing.assert_array_equal(np.concatenate(observations[4:]), np.zeros(4, np.float32))
    assert terminated == [False] * 6 + [True]
    assert all(type(r) is float for r in rewards)


def test_zero_actions_return() -> None:
    o = _expected_obs(SEED).astype(np.float64)
    _, rewards, _ = _play(np.zeros(7))
    assert rewards[:3] == [0.0, 0.0, 0.0]
    assert rewards[3:] == [-o[0], -o[1], -o[2], -o[3]]
    assert sum(rewards) == -(o[0] + o[1] + o[2] + o[3])


def test_copying_actions_return_zero() -> None:
    o = _expected_obs(SEED)
    _, rewards, _ = _play(np.array([0, 0, 0, *o], dtype=np.float32))
    assert rewards == [0.0] * 7


def test_hand_computed_rewards() -> None:
    o = _expected_obs(SEED).astype(np.float64)
    # float64 actions: offsets are exact, so every reward is a known dyadic number.
    actions = np.array([0.5, -1.0, 0.0, o[0] + 0.25, o[1] - 0.125, o[2], o[3] + 2.0])
    _, rewards, _ = _play(actions)
    assert rewards == [-0.5, -1.0, 0.0, -0.25, -0.125, 0.0, -2.0]


def test_step_after_end_raises() -> None:
    env = CopyMemoryEnv()
    env.reset(seed=0)
    for _ in range(7):
        env.step(np.zeros(1, np.float32))
    with pytest.raises(RuntimeError):
        env.step(np.zeros(1, np.float32))


@pytest.mark.filterwarnings("ignore:.*Box action space")  # the spec's unbounded action space
@pytest.mark.filterwarnings("error")
def test_check_env() -> None:
    # On the bare env: gymnasium.make's wrappers would only add checker warnings.
    check_env(CopyMemoryEnv(), skip_render_check=True)


def test_make_and_make_vec_by_id() -> None:
    assert isinstance(gymnasium.make(ID).unwrapped, CopyMemoryEnv)
    venv = gymnasium.make_vec(ID, num_envs=3, vectorization_mode="vector_entry_point")
    assert isinstance(venv, CopyMemoryVecEnv)
    assert venv.num_envs == 3
    assert venv.observation_space.shape == (3, 1) and venv.action_space.shape == (3, 1)
    assert venv.metadata["autoreset_mode"] == gymnasium.vector.AutoresetMode.NEXT_STEP


def test_vec_step_before_reset_raises() -> None:
    with pytest.raises(RuntimeError):
        CopyMemoryVecEnv(2).step(np.zeros((2, 1), np.float32))


def test_vec_int_seed_is_consecutive_seeds() -> None:
    a, b = CopyMemoryVecEnv(4), CopyMemoryVecEnv(4)
    np.testing.assert_array_equal(a.reset(seed=10)[0], b.reset(seed=[10, 11, 12, 13])[0])


def test_vec_matches_single_envs() -> None:
    seeds = [3, 1, 4, 1, 5]
    n, episodes = len(seeds), 3
    rng = np.random.default_rng(0)
    venv = gymnasium.make_vec(ID, num_envs=n, vectorization_mode="vector_entry_point")
    singles = [gymnasium.make(ID) for _ in seeds]
    obs, _ = venv.reset(seed=seeds)
    assert obs.shape == (n, 1) and obs.dtype == np.float32
    np.testing.assert_array_equal(obs, np.stack([e.reset(seed=s)[0] for e, s in zip(singles, seeds)]))
    for episode in range(episodes):
        for _ in range(7):
            actions = rng.normal(0.5, 0.5, size=(n, 1)).astype(np.float32)
            obs, rew, term, trunc, info = venv.step(actions)
            assert obs.dtype == np.float32 and rew.dtype == np.float64 and info == {}
            assert term.dtype == bool and trunc.dtype == bool
            results = [e.step(a) for e, a in zip(singles, actions)]
            np.testing.assert_array_equal(obs, np.stack([r[0] for r in results]))
            np.testing.assert_array_equal(rew, np.array([r[1] for r in results]))
            np.testing.assert_array_equal(term, [r[2] for r in results])
            np.testing.assert_array_equal(trunc, [r[3] for r in results])
        assert term.all() and not trunc.any()
        if episode < episodes - 1:  # next-step autoreset vs reset with the sub-env's own generator
            obs, rew, term, trunc, _ = venv.step(np.zeros((n, 1), np.float32))
            np.testing.assert_array_equal(obs, np.stack([e.reset()[0] for e in singles]))
            assert (rew == 0).all() and not term.any() and not trunc.any()


@pytest.mark.parametrize("steps, history", [(7, 4), (4, 4), (7, 1)])
def test_whole_episode_matches_step(steps: int, history: int) -> None:
    # play() against step() driven by the same policies: the numbers and the state after, bit for bit.
    seeds = [3, 1, 4, 1, 5]
    n = len(seeds)
    spec = PolicySpec(1, 1, history, (16, 16))
    policy = BatchForward(spec, init_population(spec, n, np.random.default_rng(steps)))
    fast, slow = CopyMemoryVecEnv(n), CopyMemoryVecEnv(n)
    obs_s = slow.reset(seed=seeds)[0]
    np.testing.assert_array_equal(fast.reset(seed=seeds)[0], obs_s)
    obs, actions, rewards = (
        np.empty((n, steps, 1), np.float32),
        np.empty((n, steps, 1), np.float32),
        np.empty((n, steps)),
    )
    term_f, trunc_f = fast.play(policy, steps, obs, actions, rewards)
    window = np.zeros((n, history), np.float32)
    for t in range(steps):
        window = np.roll(window, -1, axis=1)
        window[:, -1] = obs_s[:, 0]
        np.testing.assert_array_equal(obs[:, t], obs_s)
        a = policy(window[:, None, :])[:, 0].copy()
        np.testing.assert_array_equal(actions[:, t], a)
        obs_s, rew, term_s, trunc_s, _ = slow.step(a)
        np.testing.assert_array_equal(rewards[:, t], rew)
    np.testing.assert_array_equal(term_f, term_s)
    np.testing.assert_array_equal(trunc_f, trunc_s)
    a = np.zeros((n, 1), np.float32)
    for f, s in zip(fast.step(a), slow.step(a)):  # autoreset after 7 steps, a plain step after 4
        np.testing.assert_array_equal(f, s)


def test_whole_episode_needs_a_fresh_episode() -> None:
    venv = CopyMemoryVecEnv(2)
    spec = PolicySpec(1, 1, 4, (16, 16))
    policy = BatchForward(spec, init_population(spec, 2, np.random.default_rng(0)))
    buffers = np.empty((2, 8, 1), np.float32), np.empty((2, 8, 1), np.float32), np.empty((2, 8))
    with pytest.raises(RuntimeError):
        venv.play(policy, 7, *(b[:, :7] for b in buffers))
    venv.reset(seed=0)
    with pytest.raises(ValueError):
        venv.play(policy, 8, *buffers)
