"""Pendulum-xy (paper sec. 4.1): gymnasium's Pendulum-v1 with the angular velocity hidden.

Observation [cos θ, sin θ] float32; the dynamics, reward and reset match Pendulum-v1 bit for bit
(the float32 torque square included: see `powf_square`).
"""

from __future__ import annotations

import ctypes
import ctypes.util
import math
from typing import Any

import gymnasium
import numba
import numpy as np
from gymnasium import spaces
from gymnasium.envs.classic_control import utils
from gymnasium.vector.utils import batch_space

from pbrl.evolution.policy import forward_row
from pbrl.evolution.whole_episodes import WholeEpisodes, check_play, padded_history
from pbrl.tasks.copy_memory import reseed

try:  # the clip ufunc itself: np.clip's Python wrapper costs more than the clipping
    from numpy._core.umath import clip as _clip
except ImportError:  # numpy < 2
    from numpy.core.umath import clip as _clip

MAX_SPEED = 8.0
MAX_TORQUE = 2.0
DT = 0.05
G = 10.0
M = 1.0
L = 1.0
MAX_EPISODE_STEPS = 200
DEFAULT_X = np.pi  # default bound on |θ| at reset
DEFAULT_Y = 1.0  # default bound on |θ̇| at reset

# Constants folded exactly as gymnasium's Python expressions fold them.
_GRAVITY = 3 * G / (2 * L)
_INV_INERTIA = 3.0 / (M * L**2)
_TWO_PI = 2 * np.pi


def pendulum_reward(th: np.ndarray, thdot: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Pendulum-v1's reward -cost of the state before an update, elementwise, in gymnasium's order
    of operations: -((angle_normalize(th)**2 + 0.1*thdot**2) + 0.001*u**2), negated term by term
    (exact).

    Args:
        th, thdot: angle and angular velocity before the update, float64, any (equal) shape.
        u: the torque as applied (already clipped to [-2, 2]), same shape, in its own dtype.

    Returns:
        The reward, float64, same shape.

    θ² and θ̇² go through libm ``pow`` (``np.float_power``) like gymnasium's numpy-scalar ``x**2``,
    since ``x*x`` differs from it in the last bit now and then. For float32 u, gymnasium's ``u**2``
    is libm ``powf``; see `powf_square` for how it is matched without a Python loop over all
    elements. Elementwise only, so a whole episode's rewards can be computed in one call.
    """
    a = th + np.pi
    a %= _TWO_PI
    a -= np.pi
    np.float_power(a, 2.0, out=a)
    reward = np.float_power(thdot, 2.0)
    reward *= -0.1
    reward -= a
    u2 = powf_square(u) if u.dtype == np.float32 else np.float_power(u, 2.0)
    u2 *= -0.001
    reward += u2
    return reward


def clip_torque(u: np.ndarray) -> np.ndarray:
    """u clipped to [-2, 2] in its own dtype, as gymnasium's ``np.clip(u, -max, max)``."""
    return _clip(u, -MAX_TORQUE, MAX_TORQUE)


def pendulum_dynamics(th: np.ndarray, thdot: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """One Pendulum-v1 state update for a batch, in gymnasium's order of operations
    (`_play_kernel` does the same arithmetic per element, compiled).

    Args:
        th, thdot: angle and angular velocity, shape (N,) float64.
        u: torque as applied (clipped), shape (N,), in its own dtype (float32 for float32 actions,
            as in gymnasium: ``3/(m l^2) * u`` is then a float32 product).

    Returns:
        The new th and thdot, shape (N,) float64.
    """
    newthdot = np.sin(th)
    newthdot *= _GRAVITY
    newthdot += _INV_INERTIA * u
    newthdot *= DT
    newthdot += thdot
    _clip(newthdot, -MAX_SPEED, MAX_SPEED, out=newthdot)
    newth = newthdot * DT
    newth += th
    return newth, newthdot


def pendulum_step(th: np.ndarray, thdot: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One Pendulum-v1 step for a batch: `clip_torque`, `pendulum_reward` of the state before the
    update, `pendulum_dynamics`.

    Args:
        th, thdot: angle and angular velocity, shape (N,) float64.
        u: torque, shape (N,); clipped to [-2, 2], kept in its own dtype (float32 for float32 actions)
            as gymnasium does.

    Returns:
        New th and thdot, shape (N,) float64, and the reward -cost of the state before the update,
        shape (N,) float64.
    """
    u = clip_torque(u)
    reward = pendulum_reward(th, thdot, u)
    newth, newthdot = pendulum_dynamics(th, thdot, u)
    return newth, newthdot, reward


_libm = ctypes.CDLL(ctypes.util.find_library("m") or "libm.so.6")
_libm.powf.restype = ctypes.c_float
_libm.powf.argtypes = (ctypes.c_float, ctypes.c_float)


def powf_square(u: np.ndarray) -> np.ndarray:
    """libm ``powf(u, 2)`` for a float32 array (any shape), bit for bit, vectorised.

    u² is exact in float64 (a 24-bit mantissa squared fits in 53 bits), so rounding it to float32
    gives the correctly rounded square. libm's powf computes it with a tiny error before rounding,
    so it can only round differently when the exact square lies (almost) on a float32 rounding
    midpoint: when the 29 mantissa bits that rounding drops are close to 1000...0. Those rare
    elements are recomputed with libm's powf itself.
    """
    exact = np.multiply(u, u, dtype=np.float64)  # exact: both factors are widened first (any memory order)
    dropped = np.bitwise_and(exact.view(np.int64), _DROPPED_BITS)
    # Measured on 2.5·10^6 random u: powf rounds differently only within 0.0032·2^28 of the
    # midpoint; 2^23 = 0.03·2^28 leaves a tenfold margin and sends ~3 % of elements to libm.
    # |dropped - midpoint| <= near, as one unsigned comparison: dropped - (midpoint - near) in [0, 2 near].
    dropped -= _MIDPOINT - _NEAR
    risky = np.flatnonzero(dropped.view(np.uint64) <= _TWO_NEAR)
    out = exact.astype(np.float32, order="C")  # C order: flatnonzero's indices, and a view below
    if risky.size:
        flat_u, flat_out = u.reshape(-1), out.reshape(-1)
        for i in risky.tolist():
            flat_out[i] = _libm.powf(float(flat_u[i]), 2.0)
    return out


_DROPPED_BITS = np.int64(2**29 - 1)
_MIDPOINT = np.int64(2**28)
_NEAR = np.int64(2**23)
_TWO_NEAR = np.uint64(2**24)


def _observe(th: np.ndarray) -> np.ndarray:
    """[cos θ, sin θ] computed in float64 and rounded to float32; (N,) -> (N, 2)."""
    obs = np.empty((th.shape[0], 2), dtype=np.float32)
    np.cos(th, out=obs[:, 0], casting="same_kind")
    np.sin(th, out=obs[:, 1], casting="same_kind")
    return obs


def _reset_high(options: dict[str, Any] | None) -> np.ndarray:
    """Upper bounds (|θ|, |θ̇|) of the uniform reset distribution, shape (2,) float64."""
    if options is None:
        return np.array([DEFAULT_X, DEFAULT_Y])
    x = utils.verify_number_and_cast(options.get("x_init", DEFAULT_X))
    y = utils.verify_number_and_cast(options.get("y_init", DEFAULT_Y))
    return np.array([x, y])


def _spaces() -> tuple[spaces.Box, spaces.Box]:
    obs_space = spaces.Box(-1.0, 1.0, (2,), np.float32)
    act_space = spaces.Box(-MAX_TORQUE, MAX_TORQUE, (1,), np.float32)
    return obs_space, act_space


class PendulumXYEnv(gymnasium.Env[np.ndarray, np.ndarray]):
    """Single Pendulum-xy env. Observation (2,) float32, action (1,) float32 torque in [-2, 2].

    ``state`` is (θ, θ̇), shape (2,) float64, as in gymnasium. No time limit here: registration
    adds ``TimeLimit(200)``.
    """

    metadata: dict[str, Any] = {"render_modes": [], "render_fps": 30}

    def __init__(self, render_mode: str | None = None) -> None:
        self.render_mode = render_mode
        self.observation_space, self.action_space = _spaces()
        self.state = np.zeros(2)

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Draw (θ, θ̇) ~ U(-high, high); returns the observation, shape (2,) float32."""
        super().reset(seed=seed)
        high = _reset_high(options)
        self.state = self.np_random.uniform(low=-high, high=high)
        return _observe(self.state[None, 0])[0], {}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """Apply torque ``action`` (1,); returns obs (2,) float32 and the reward as a Python float."""
        th, thdot, reward = pendulum_step(self.state[0:1], self.state[1:2], np.asarray(action).reshape(1))
        self.state = np.concatenate([th, thdot])
        return _observe(th)[0], float(reward[0]), False, False, {}


class PendulumXYVecEnv(gymnasium.vector.VectorEnv, WholeEpisodes):
    """Batched Pendulum-xy with next-step autoreset; sub-env i matches a ``PendulumXYEnv`` (with its
    200-step ``TimeLimit``) seeded alike.

    Observations (num_envs, 2) float32, actions (num_envs, 1), rewards (num_envs,) float64.
    All sub-envs run in lockstep and are truncated after ``max_episode_steps`` steps.
    ``play`` (`pbrl.evolution.whole_episodes`) plays one whole episode with the same numbers.
    """

    metadata: dict[str, Any] = {
        "render_modes": [],
        "autoreset_mode": gymnasium.vector.AutoresetMode.NEXT_STEP,
    }

    def __init__(
        self, num_envs: int, max_episode_steps: int = MAX_EPISODE_STEPS, render_mode: str | None = None
    ) -> None:
        self.num_envs = num_envs
        self.max_episode_steps = max_episode_steps
        self.render_mode = render_mode
        self.single_observation_space, self.single_action_space = _spaces()
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self._rngs: list[np.random.Generator | None] = [None] * num_envs
        self._th = np.zeros(num_envs)
        self._thdot = np.zeros(num_envs)
        self._high = _reset_high(None)
        self._t = 0
        self._needs_reset = True
        self._false = np.zeros(num_envs, dtype=bool)
        self._true = np.ones(num_envs, dtype=bool)

    @property
    def state(self) -> np.ndarray:
        """(θ, θ̇) of every sub-env, shape (num_envs, 2) float64 (a copy)."""
        return np.stack([self._th, self._thdot], axis=1)

    def _reset_all(self) -> np.ndarray:
        # Same arithmetic as Generator.uniform(low=-high, high=high) (low + (high - low) * U[0, 1)),
        # vectorised, because uniform() with array bounds costs ~10 us per call.
        u01 = np.empty((self.num_envs, 2))
        for i, rng in enumerate(self._rngs):
            assert rng is not None
            u01[i] = rng.random(2)
        low = -self._high
        state = (self._high - low) * u01
        state += low
        self._th, self._thdot = state[:, 0].copy(), state[:, 1].copy()
        self._t = 0
        self._needs_reset = False
        return _observe(self._th)

    def reset(
        self,
        *,
        seed: int | list[int | None] | None = None,
        options: dict[str, Any] | None = None,
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Reset all sub-envs (``options`` x_init/y_init apply to all, also to later autoresets);
        returns obs (num_envs, 2) float32."""
        reseed(self._rngs, seed)
        self._high = _reset_high(options)
        return self._reset_all(), {}

    def step(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        """Apply torques (num_envs, 1); returns obs (num_envs, 2) float32, rewards (num_envs,) float64,
        terminated and truncated (num_envs,) bool, info {}."""
        if self._needs_reset:  # next-step autoreset
            if self._rngs[0] is None:
                raise RuntimeError("Call reset() before step().")
            obs = self._reset_all()
            return obs, np.zeros(self.num_envs), self._false.copy(), self._false.copy(), {}
        self._th, self._thdot, reward = pendulum_step(self._th, self._thdot, np.asarray(actions)[:, 0])
        self._t += 1
        done = self._t >= self.max_episode_steps
        self._needs_reset = done
        truncated = (self._true if done else self._false).copy()
        return _observe(self._th), reward, self._false.copy(), truncated, {}

    # Whole episodes (pbrl.evolution.whole_episodes): the arithmetic of `step` in one compiled loop
    # (`_play_kernel`); the rewards, which nothing in the episode reads, in one numpy call at the
    # end from the states kept per step, so the float32 torque square stays libm's (`powf_square`).
    def play(self, policy, steps, obs_out, actions_out, rewards_out):
        check_play(self._needs_reset, self._t, steps, self.max_episode_steps)
        history = policy.spec.history
        padded = padded_history(_observe(self._th), history, steps)
        u = np.empty((steps, self.num_envs), dtype=np.float32)  # the torques as applied
        th, thdot = (
            np.empty((steps + 1, self.num_envs)),
            np.empty((steps + 1, self.num_envs)),
        )  # row k: the state before step k
        th[0], thdot[0] = self._th, self._thdot
        _play_kernel(policy.params, policy.layout, policy.hidden, padded.reshape(self.num_envs, -1), u, th, thdot)
        obs_out[...] = padded[:, history - 1 :]
        actions_out[..., 0] = u.T
        rewards_out[...] = pendulum_reward(th[:steps], thdot[:steps], u).T
        self._th, self._thdot = th[steps].copy(), thdot[steps].copy()
        self._t += steps
        done = self._t >= self.max_episode_steps
        self._needs_reset = done
        return self._false.copy(), (self._true if done else self._false).copy()

    def last_observation(self) -> np.ndarray:
        return _observe(self._th)


@numba.njit(cache=True, nogil=True, boundscheck=False)
def _play_kernel(params, layout, hidden, padded, u, th, thdot):  # pragma: no cover - compiled
    """Episode after episode (policy p's weights stay in cache for its whole episode), step by
    step: policy p acts on its window of padded[p] ((steps + H - 1) * 2 float32, as
    `padded_history` lays it out), the torque is clipped to the action space [-2, 2] (which
    makes `step`'s own clip a no-op) into u[t, p], the state goes from row t to row t + 1 of th,
    thdot (steps + 1, N) float64 as `pendulum_dynamics` computes it, and [cos, sin] of the new
    angle (float64, rounded to float32) is the next row of padded[p]."""
    steps, n = u.shape
    width = padded.shape[1] // 2 - steps + 1  # H
    a = np.empty(1, dtype=np.float32)
    for p in range(n):
        row, obs = params[p], padded[p]
        for t in range(steps):
            forward_row(row, layout, obs[2 * t : 2 * (t + width)], hidden, a)
            v = a[0]
            if v < -MAX_TORQUE:  # NaN passes through, as np.maximum / np.minimum
                v = np.float32(-MAX_TORQUE)
            elif v > MAX_TORQUE:
                v = np.float32(MAX_TORQUE)
            u[t, p] = v
            # gymnasium: thdot + (3g/(2l) sin th + 3/(ml^2) u) dt, the u term a float32 product
            newthdot = math.sin(th[t, p]) * _GRAVITY
            newthdot += np.float64(np.float32(_INV_INERTIA) * v)
            newthdot *= DT
            newthdot += thdot[t, p]
            if newthdot < -MAX_SPEED:
                newthdot = -MAX_SPEED
            elif newthdot > MAX_SPEED:
                newthdot = MAX_SPEED
            newth = newthdot * DT
            newth += th[t, p]
            th[t + 1, p], thdot[t + 1, p] = newth, newthdot
            if t + 1 < steps:  # the observation after the last step is not kept
                k = 2 * (t + width)
                obs[k] = math.cos(newth)
                obs[k + 1] = math.sin(newth)
