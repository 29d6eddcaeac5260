"""Population-batched episodes: every policy plays one episode, all in lockstep.

Gymnasium sits at the edge: the vector env steps all N episodes in one call; the policies'
forward pass is one batched matmul per layer. Per-step arrays are float32, returns float64.

Envs of `pbrl.envs` also offer lockstep episodes (`pbrl.envs.lockstep`): the same numbers as
``env.step`` with far fewer numpy calls per step; any other vector env goes through ``env.step``.
"""

from __future__ import annotations

from dataclasses import dataclass

import gymnasium as gym
import numpy as np
from numpy.lib.stride_tricks import as_strided

from pbrl.envs.lockstep import LockstepEpisodes
from pbrl.policy import BatchForward, PolicySpec


@dataclass
class Episodes:
    """N episodes of T steps."""

    obs: np.ndarray  # (N, T, obs_dim) float32: O_t, the observation A_t was chosen on
    actions: np.ndarray  # (N, T, act_dim) float32, clipped to the action space as the env applies them
    rewards: np.ndarray  # (N, T) float32: R_{t+1}
    seeds: np.ndarray  # (N,) int64 reset seeds

    @property
    def returns(self) -> np.ndarray:
        """(N,) float64 true returns: rewards accumulated in float64."""
        return self.rewards.sum(axis=1, dtype=np.float64)

    def features(self) -> np.ndarray:
        """(N, T, obs_dim + act_dim) float32: the return model's per-step input."""
        return np.concatenate([self.obs, self.actions], axis=2)


def rollout(env: gym.vector.VectorEnv, spec: PolicySpec, params: np.ndarray, seeds: np.ndarray, steps: int) -> Episodes:
    """Run policy i (params[i], (N, D)) for one episode from reset seed seeds[i] in sub-env i."""
    n, h, d = params.shape[0], spec.history, spec.obs_dim
    assert env.num_envs == n, f"vector env has {env.num_envs} sub-envs, population batch is {n}"
    low, high = env.single_action_space.low, env.single_action_space.high
    bounded = bool(np.isfinite(low).all() and np.isfinite(high).all())
    # Observation history, zero-padded so that the window at step t is padded[:, t : t + H].
    padded = np.zeros((n, steps + h - 1, d), dtype=np.float32)
    # windows[t] is the policies' input at step t, padded[:, t : t + H] as (N, 1, H * obs_dim):
    # the very view (strides included) that forward()'s x[:, None, :] makes of it.
    s_n, s_t, s_x = padded.strides
    windows = as_strided(padded, shape=(steps, n, 1, h * d), strides=(s_t, s_n, 0, s_x), writeable=False)
    actions = np.empty((n, steps, spec.act_dim), dtype=np.float32)
    rewards = np.empty((n, steps), dtype=np.float32)
    policy = BatchForward(spec, params)
    obs, _ = env.reset(seed=[int(s) for s in seeds])
    padded[:, h - 1] = obs
    if isinstance(env, LockstepEpisodes):
        env.begin(steps)
        last = np.empty((n, d), dtype=np.float32)  # the observation after the last step is not kept
        for t in range(steps):
            a = _act(policy(windows[t]), actions[:, t], bounded, low, high)
            env.advance(a, padded[:, t + h] if t + 1 < steps else last)
        terminated, truncated = env.end(actions, rewards)
    else:
        for t in range(steps):
            if t:
                padded[:, t + h - 1] = obs
            a = _act(policy(windows[t]), actions[:, t], bounded, low, high)
            obs, r, terminated, truncated, _ = env.step(a)
            rewards[:, t] = r
    done = np.logical_or(terminated, truncated)
    assert done.all(), f"episodes did not end after {steps} steps"
    return Episodes(padded[:, h - 1 :].copy(), actions, rewards, np.asarray(seeds, dtype=np.int64))


def _act(out: np.ndarray, a: np.ndarray, bounded: bool, low: np.ndarray, high: np.ndarray) -> np.ndarray:
    """The policies' outputs (N, 1, act_dim), clipped to the action space where it is bounded, into a."""
    if bounded:
        np.maximum(out[:, 0], low, out=a)
        np.minimum(a, high, out=a)
    else:
        a[...] = out[:, 0]
    return a
