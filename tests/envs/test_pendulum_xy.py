"""Pendulum-xy: bit-exact against gymnasium's Pendulum-v1, env checker, batched == single."""

import importlib
import warnings

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import pbrl  # noqa: F401  (registers the envs)
import pbrl.envs
from pbrl.envs import ENV_IDS, PendulumXYEnv, PendulumXYVecEnv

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

    from pbrl.envs.pendulum_xy import _powf_square

    libm = ctypes.CDLL(ctypes.util.find_library("m") or "libm.so.6")
    libm.powf.restype, libm.powf.argtypes = ctypes.c_float, (ctypes.c_float, ctypes.c_float)
    rng = np.random.default_rng(11)
    u = np.concatenate([rng.uniform(-2, 2, 300_000), rng.standard_normal(20_000) * 1e-3]).astype(np.float32)
    ref = np.array([libm.powf(float(x), 2.0) for x in u], dtype=np.float32)
    naive = (u.astype(np.float64) ** 2).astype(np.float32)
    assert (naive != ref).sum() > 50  # the case this guards against does occur
    np.testing.assert_array_equal(_powf_square(u).view(np.int32), ref.view(np.int32))
    # any shape and memory order (a lockstep episode squares a (steps, N) block at once)
    block = u[:96_000].reshape(-1, 32)
    for arr, want in ((block, ref[:96_000].reshape(-1, 32)), (block.T, ref[:96_000].reshape(-1, 32).T)):
        np.testing.assert_array_equal(_powf_square(arr).view(np.int32), want.view(np.int32))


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
        importlib.reload(pbrl.envs)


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


def _lockstep_vs_step(seeds: list[int], steps: int, actions: np.ndarray) -> None:
    """Lockstep episodes (begin/advance/end) give step()'s numbers bit for bit, and leave the env
    in step()'s state (next-step autoreset included)."""
    fast, slow = PendulumXYVecEnv(len(seeds)), PendulumXYVecEnv(len(seeds))
    obs_f, _ = fast.reset(seed=seeds)
    obs_s, _ = slow.reset(seed=seeds)
    np.testing.assert_array_equal(obs_f, obs_s)
    fast.begin(steps)
    got = np.full((len(seeds), steps, 2), np.nan, np.float32)
    for t in range(steps):
        fast.advance(actions[:, t], got[:, t])
        obs_s, rew_s, term_s, trunc_s, _ = slow.step(actions[:, t])
        np.testing.assert_array_equal(got[:, t], obs_s)
    rewards = np.empty((len(seeds), steps))
    term_f, trunc_f = fast.end(actions, rewards)
    # the last step's rewards via step(): compare all of them by replaying
    replay = PendulumXYVecEnv(len(seeds))
    replay.reset(seed=seeds)
    ref = np.stack([replay.step(actions[:, t])[1] for t in range(steps)], axis=1)
    np.testing.assert_array_equal(rewards, ref)
    np.testing.assert_array_equal(term_f, term_s)
    np.testing.assert_array_equal(trunc_f, trunc_s)
    np.testing.assert_array_equal(fast.state, slow.state)
    a = np.zeros((len(seeds), 1), np.float32)
    for f, s in zip(fast.step(a), slow.step(a)):  # autoreset (after 200 steps) or a plain step
        np.testing.assert_array_equal(f, s)


@pytest.mark.parametrize("steps", [200, 37])
def test_lockstep_episode_matches_step(steps: int) -> None:
    seeds = [0, 1, 2, 7, 12345, 99, 4, 5]
    rng = np.random.default_rng(steps)
    actions = rng.uniform(-2, 2, size=(len(seeds), steps, 1)).astype(np.float32)
    actions[0, :4, 0] = [2.0, -2.0, 2.0, -2.0]  # the action space's bounds exactly
    _lockstep_vs_step(seeds, steps, actions)


def test_lockstep_episode_matches_gymnasium_pendulum() -> None:
    venv = PendulumXYVecEnv(len(SEEDS))
    obs, _ = venv.reset(seed=SEEDS)
    actions = np.stack([np.clip(_actions(s, 200), -2, 2) for s in SEEDS])  # (N, 200, 1) in the action space
    got = np.empty((len(SEEDS), 201, 2), np.float32)
    got[:, 0] = obs
    venv.begin(200)
    for t in range(200):
        venv.advance(actions[:, t], got[:, t + 1])
    rewards = np.empty((len(SEEDS), 200))
    _, truncated = venv.end(actions, rewards)
    assert truncated.all()
    for i, seed in enumerate(SEEDS):
        ref = gymnasium.make("Pendulum-v1")
        ref_obs, _ = ref.reset(seed=seed)
        np.testing.assert_array_equal(got[i, 0], ref_obs[:2])
        for t in range(200):
            ref_obs, ref_r, *_ = ref.step(actions[i, t])
            np.testing.assert_array_equal(got[i, t + 1], ref_obs[:2])
            assert rewards[i, t] == ref_r


def test_lockstep_needs_a_fresh_episode() -> None:
    venv = PendulumXYVecEnv(2)
    with pytest.raises(RuntimeError):
        venv.begin(200)  # before reset
    venv.reset(seed=0)
    venv.step(np.zeros((2, 1), np.float32))
    with pytest.raises(RuntimeError):
        venv.begin(200)  # mid-episode
    venv.reset(seed=0)
    with pytest.raises(ValueError):
        venv.begin(201)  # past the time limit
