"""Pendulum-xy: bit-exact against gymnasium's Pendulum-v1, env checker, batched == single."""

import importlib
import warnings

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import pbrl
import pbrl.tasks
from pbrl.evolution.policy import BatchForward, PolicySpec, init_population
from pbrl.tasks import ENV_IDS, PendulumXYEnv, PendulumXYVecEnv

ID = ENV_IDS["pendulum_xy"]
SEEDS = [0, 1, 2, 7, 12345]


def _actions(seed: int, steps: int) -> np.ndarray:
    """(steps, 1) float32 torques in [-5, 5], exactly ±5 and ±2 included (out of range gets clipped)."""
    a = np.random.default_rng(seed).uniform(-5, 5, size=(steps, 1))
    a[:4, 0] = [5.0, -5.0, 2.0, -2.0]
    return a.astype(np.float32)


def _compare_with_gymnasium(seed: int, options: dict | None = None) -> None:
    ours, theirs = gymnasium.make(ID), gymnasium.make("Pendulum-v1")
    obs, _ = ours.reset(seed=seed, options=options)
    ref_obs, _ = theirs.reset(seed=seed, options=options)
    np.testing.assert_array_equal(obs, ref_obs[:2])
    np.testing.assert_array_equal(ours.unwrapped.state, theirs.unwrapped.state)
    for t, a in enumerate(_actions(seed, 200), start=1):
        obs, r, term, trunc, _ = ours.step(a)
        ref_obs, ref_r, ref_term, ref_trunc, _ = theirs.step(a)
        assert ours.unwrapped.state.dtype == np.float64
        np.testing.assert_array_equal(ours.unwrapped.state, theirs.unwrapped.state)
        assert obs.dtype == np.float32 and obs.shape == (2,)
        np.testing.assert_array_equal(obs, ref_obs[:2])
        assert r == ref_r
        assert term is False and ref_term is False
        assert trunc == ref_trunc == (t == 200)


@pytest.mark.parametrize("seed", SEEDS)
def test_matches_gymnasium_pendulum_exactly(seed: int) -> None:
    _compare_with_gymnasium(seed)


def test_reset_options_match_gymnasium() -> None:
    _compare_with_gymnasium(3, options={"x_init": 0.5, "y_init": 3.0})


def test_torque_square_is_libm_powf_bit_for_bit() -> None:
    # gymnasium squares the float32 torque with libm powf; ours must give the same bits,
    # including near float32 rounding midpoints where correctly rounded u*u differs.
    import ctypes
    import ctypes.util

    from pbrl.tasks.pendulum_xy import powf_square

    libm = ctypes.CDLL(ctypes.util.find_library("m") or "libm.so.6")
    libm.powf.restype, libm.powf.argtypes = ctypes.c_float, (ctypes.c_float, ctypes.c_float)
    rng = np.random.default_rng(11)
    u = np.concatenate([rng.uniform(-2, 2, 300_000), rng.standard_normal(20_000) * 1e-3]).astype(np.float32)
    ref = np.array([libm.powf(float(x), 2.0) for x in u], dtype=np.float32)
    naive = (u.astype(np.float64) ** 2).astype(np.float32)
    assert (naive != ref).sum() > 50  # the case this guards against does occur
    np.testing.assert_array_equal(powf_square(u).view(np.int32), ref.view(np.int32))
    # any shape and memory order (a lockstep episode squares a (steps, N) block at once)
    block = u[:96_000].reshape(-1, 32)
    for arr, want in ((block, ref[:96_000].reshape(-1, 32)), (block.T, ref[:96_000].reshape(-1, 32).T)):
        np.testing.assert_array_equal(powf_square(arr).view(np.int32), want.view(np.int32))


@pytest.mark.filterwarnings("ignore:.*symmetric and normalized space")  # Pendulum-v1's own [-2, 2]
@pytest.mark.filterwarnings("error")
def test_check_env() -> None:
    # On the bare env: gymnasium.make's wrappers would only add checker warnings.
    check_env(PendulumXYEnv(), skip_render_check=True)


def test_make_and_make_vec_by_id() -> None:
    env = gymnasium.make(ID)
    assert isinstance(env.unwrapped, PendulumXYEnv) and env.spec.max_episode_steps == 200
    assert env.observation_space == gymnasium.spaces.Box(-1, 1, (2,), np.float32)
    assert env.action_space == gymnasium.spaces.Box(-2, 2, (1,), np.float32)
    venv = gymnasium.make_vec(ID, num_envs=4, vectorization_mode="vector_entry_point")
    assert isinstance(venv, PendulumXYVecEnv) and venv.max_episode_steps == 200
    assert venv.observation_space.shape == (4, 2) and venv.action_space.shape == (4, 1)
    assert venv.metadata["autoreset_mode"] == gymnasium.vector.AutoresetMode.NEXT_STEP


def test_vec_reset_options_match_single_envs() -> None:
    options = {"x_init": 0.5, "y_init": 3.0}
    venv = PendulumXYVecEnv(len(SEEDS))
    obs, _ = venv.reset(seed=SEEDS, options=options)
    singles = [PendulumXYEnv() for _ in SEEDS]
    ref = np.stack([e.reset(seed=s, options=options)[0] for e, s in zip(singles, SEEDS)])
    np.testing.assert_array_equal(obs, ref)
    np.testing.assert_array_equal(venv.state, np.stack([e.state for e in singles]))
    assert (np.abs(venv.state) <= [0.5, 3.0]).all()


def test_reimport_does_not_reregister() -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        importlib.reload(pbrl.tasks)


def test_vec_matches_single_envs() -> None:
    n, steps = len(SEEDS), 200
    rng = np.random.default_rng(0)
    venv = gymnasium.make_vec(ID, num_envs=n, vectorization_mode="vector_entry_point")
    singles = [gymnasium.make(ID) for _ in SEEDS]
    obs, _ = venv.reset(seed=SEEDS)
    assert obs.shape == (n, 2) and obs.dtype == np.float32
    np.testing.assert_array_equal(obs, np.stack([e.reset(seed=s)[0] for e, s in zip(singles, SEEDS)]))
    for episode in range(2):
        for _ in range(steps):
            actions = rng.uniform(-3, 3, size=(n, 1)).astype(np.float32)
            obs, rew, term, trunc, info = venv.step(actions)
            assert obs.dtype == np.float32 and rew.dtype == np.float64 and info == {}
            results = [e.step(a) for e, a in zip(singles, actions)]
            np.testing.assert_array_equal(obs, np.stack([r[0] for r in results]))
            np.testing.assert_array_equal(rew, np.array([r[1] for r in results]))
            np.testing.assert_array_equal(term, [r[2] for r in results])
            np.testing.assert_array_equal(trunc, [r[3] for r in results])
            np.testing.assert_array_equal(venv.unwrapped.state, np.stack([e.unwrapped.state for e in singles]))
        assert trunc.all() and not term.any()
        if episode == 0:  # next-step autoreset vs reset with the sub-env's own generator
            obs, rew, term, trunc, _ = venv.step(np.zeros((n, 1), np.float32))
            np.testing.assert_array_equal(obs, np.stack([e.reset()[0] for e in singles]))
            assert (rew == 0).all() and not term.any() and not trunc.any()


def _policy(n: int, history: int = 8, scale: float = 4.0) -> BatchForward:
    """n Table-1 memory policies, weights scaled up so that the torque clipping is exercised."""
    spec = PolicySpec(2, 1, history, (32, 64))
    return BatchForward(spec, init_population(spec, n, np.random.default_rng(history)) * scale)


def _play_vs_step(seeds: list[int], steps: int, policy: BatchForward) -> None:
    """A whole episode (play) gives the numbers of step() driven by the same policies bit for bit,
    and leaves the env in step()'s state (next-step autoreset included)."""
    n, h = len(seeds), policy.spec.history
    fast, slow = PendulumXYVecEnv(n), PendulumXYVecEnv(n)
    obs_s, _ = slow.reset(seed=seeds)
    np.testing.assert_array_equal(fast.reset(seed=seeds)[0], obs_s)
    obs, actions, rewards = (
        np.empty((n, steps, 2), np.float32),
        np.empty((n, steps, 1), np.float32),
        np.empty((n, steps)),
    )
    term_f, trunc_f = fast.play(policy, steps, obs, actions, rewards)
    window = np.zeros((n, h, 2), np.float32)
    for t in range(steps):
        window = np.roll(window, -1, axis=1)
        window[:, -1] = obs_s
        np.testing.assert_array_equal(obs[:, t], obs_s)
        a = np.clip(policy(window.reshape(n, 1, -1))[:, 0], -2, 2)
        np.testing.assert_array_equal(actions[:, t], a)
        obs_s, rew_s, term_s, trunc_s, _ = slow.step(a)
        np.testing.assert_array_equal(rewards[:, t], rew_s)
    np.testing.assert_array_equal(term_f, term_s)
    np.testing.assert_array_equal(trunc_f, trunc_s)
    np.testing.assert_array_equal(fast.state, slow.state)
    a = np.zeros((n, 1), np.float32)
    for f, s in zip(fast.step(a), slow.step(a)):  # autoreset (after 200 steps) or a plain step
        np.testing.assert_array_equal(f, s)


@pytest.mark.parametrize("steps, history", [(200, 8), (37, 8), (200, 1)])
def test_whole_episode_matches_step(steps: int, history: int) -> None:
    policy = _policy(8, history)
    _play_vs_step([0, 1, 2, 7, 12345, 99, 4, 5], steps, policy)


def test_whole_episode_matches_gymnasium_pendulum() -> None:
    # The compiled episode's own dynamics against gymnasium's Pendulum-v1 replaying its actions.
    venv, policy = PendulumXYVecEnv(len(SEEDS)), _policy(len(SEEDS))
    venv.reset(seed=SEEDS)
    obs, actions, rewards = (
        np.empty((len(SEEDS), 200, 2), np.float32),
        np.empty((len(SEEDS), 200, 1), np.float32),
        np.empty((len(SEEDS), 200)),
    )
    _, truncated = venv.play(policy, 200, obs, actions, rewards)
    assert truncated.all()
    assert (np.abs(actions) == 2.0).any() and (np.abs(actions) < 2.0).any()  # clipped and not
    for i, seed in enumerate(SEEDS):
        ref = gymnasium.make("Pendulum-v1")
        ref_obs, _ = ref.reset(seed=seed)
        for t in range(200):
            np.testing.assert_array_equal(obs[i, t], ref_obs[:2])
            ref_obs, ref_r, *_ = ref.step(actions[i, t])
            assert rewards[i, t] == ref_r


def test_whole_episode_needs_a_fresh_episode() -> None:
    venv, policy = PendulumXYVecEnv(2), _policy(2)
    buffers = np.empty((2, 200, 2), np.float32), np.empty((2, 200, 1), np.float32), np.empty((2, 200))
    with pytest.raises(RuntimeError):
        venv.play(policy, 200, *buffers)  # before reset
    venv.reset(seed=0)
    venv.step(np.zeros((2, 1), np.float32))
    with pytest.raises(RuntimeError):
        venv.play(policy, 200, *buffers)  # mid-episode
    venv.reset(seed=0)
    with pytest.raises(ValueError):
        venv.play(policy, 201, *buffers)  # past the time limit
