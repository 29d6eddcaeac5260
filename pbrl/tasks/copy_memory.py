"""Copy Memory task (paper sec. 4.1, eq. 3 and 4).

Observations O_0..O_3 ~ U(0, 1), O_4..O_7 = 0. Step t (t = 0..6) with action A_t gives
R_{t+1} = -|A_t| for t < 3 and -|A_t - O_{t-3}| for t >= 3; the episode terminates after 7 steps.
"""

from __future__ import annotations

from typing import Any

import gymnasium
import numba
import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from gymnasium.vector.utils import batch_space

from pbrl.evolution.policy import forward_row
from pbrl.evolution.whole_episodes import WholeEpisodes, check_play, padded_history

N_RANDOM = 4  # observations O_0..O_3 are random
EPISODE_LENGTH = 7  # steps per episode


def _draw(rng: np.random.Generator, obs: np.ndarray) -> None:
    """Draw O_0..O_3 into ``obs`` (shape (8,) float32, entries 4..7 stay 0)."""
    obs[:N_RANDOM] = rng.uniform(0, 1, size=N_RANDOM)


def _reward_targets(obs: np.ndarray) -> np.ndarray:
    """Reward targets (0, 0, 0, O_0, .., O_3) in float64 from the float32 observations the agent sees;
    (..., 8) -> (..., 7)."""
    targets = np.zeros(obs.shape[:-1] + (EPISODE_LENGTH,), dtype=np.float64)
    targets[..., EPISODE_LENGTH - N_RANDOM :] = obs[..., :N_RANDOM]
    return targets


def reseed(rngs: list[np.random.Generator | None], seed: int | list[int | None] | None) -> None:
    """Seed the per-sub-env generators in place like gymnasium's vector envs do.

    An int ``s`` seeds sub-env i with ``s + i``; a list gives one seed (or None) per sub-env;
    None keeps the existing generators. Sub-envs without a generator get a randomly seeded one.
    """
    n = len(rngs)
    if seed is None:
        seed = [None] * n
    elif isinstance(seed, (int, np.integer)):
        seed = [int(seed) + i for i in range(n)]
    if len(seed) != n:
        raise ValueError(f"Expected {n} seeds, got {len(seed)}.")
    for i, s in enumerate(seed):
        if s is None and rngs[i] is None:
            rngs[i] = seeding.np_random(None)[0]
        elif s is not None:
            # seeding.np_random(s)'s generator, Generator(PCG64(SeedSequence(s))), without its checks
            # and bookkeeping (a quarter of its cost; 40 resets a generation)
            if not (isinstance(s, (int, np.integer)) and s >= 0):
                raise ValueError(f"reset seed {s!r}: a non-negative integer or None")
            rngs[i] = np.random.Generator(np.random.PCG64(int(s)))


class CopyMemoryEnv(gymnasium.Env[np.ndarray, np.ndarray]):
    """Single Copy Memory env. Observation (1,) float32 in [0, 1]; action (1,) float32, unbounded."""

    metadata: dict[str, Any] = {"render_modes": []}

    def __init__(self, render_mode: str | None = None) -> None:
        self.render_mode = render_mode
        self.observation_space = spaces.Box(0.0, 1.0, (1,), np.float32)
        self.action_space = spaces.Box(-np.inf, np.inf, (1,), np.float32)
        self._obs = np.zeros(EPISODE_LENGTH + 1, dtype=np.float32)
        self._targets = np.zeros(EPISODE_LENGTH, dtype=np.float64)
        self._t = EPISODE_LENGTH  # no episode running until reset

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Start an episode; returns O_0 with shape (1,) float32."""
        super().reset(seed=seed)
        self._obs = np.zeros(EPISODE_LENGTH + 1, dtype=np.float32)
        _draw(self.np_random, self._obs)
        self._targets = _reward_targets(self._obs)
        self._t = 0
        return self._obs[0:1].copy(), {}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """Take action A_t, shape (1,); returns O_{t+1} (1,) float32 and R_{t+1} as a Python float."""
        t = self._t
        if t >= EPISODE_LENGTH:
            raise RuntimeError("Episode is over; call reset() first.")
        a = float(np.asarray(action).reshape(-1)[0])
        reward = -abs(a - float(self._targets[t]))
        self._t = t + 1
        return self._obs[t + 1 : t + 2].copy(), reward, self._t == EPISODE_LENGTH, False, {}


class CopyMemoryVecEnv(gymnasium.vector.VectorEnv, WholeEpisodes):
    """Batched Copy Memory with next-step autoreset; sub-env i matches a ``CopyMemoryEnv`` seeded alike.

    Observations (num_envs, 1) float32, actions (num_envs, 1), rewards (num_envs,) float64.
    All sub-envs run in lockstep (episodes have a fixed length).
    ``play`` (`pbrl.evolution.whole_episodes`) plays one whole episode with the same numbers.
    """

    metadata: dict[str, Any] = {
        "render_modes": [],
        "autoreset_mode": gymnasium.vector.AutoresetMode.NEXT_STEP,
    }

    def __init__(self, num_envs: int, render_mode: str | None = None) -> None:
        self.num_envs = num_envs
        self.render_mode = render_mode
        self.single_observation_space = spaces.Box(0.0, 1.0, (1,), np.float32)
        self.single_action_space = spaces.Box(-np.inf, np.inf, (1,), np.float32)
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self._rngs: list[np.random.Generator | None] = [None] * num_envs
        self._obs = np.zeros((num_envs, EPISODE_LENGTH + 1), dtype=np.float32)
        self._targets = np.zeros((num_envs, EPISODE_LENGTH), dtype=np.float64)
        self._t = 0
        self._needs_reset = True
        self._zeros = np.zeros(num_envs, dtype=np.float64)
        self._false = np.zeros(num_envs, dtype=bool)
        self._true = np.ones(num_envs, dtype=bool)

    def _reset_all(self) -> np.ndarray:
        for i, rng in enumerate(self._rngs):
            assert rng is not None
            _draw(rng, self._obs[i])
        self._targets = _reward_targets(self._obs)
        self._t = 0
        self._needs_reset = False
        return self._obs[:, 0:1].copy()

    def reset(
        self,
        *,
        seed: int | list[int | None] | None = None,
        options: dict[str, Any] | None = None,
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Reset all sub-envs; returns O_0 with shape (num_envs, 1) float32."""
        reseed(self._rngs, seed)
        return self._reset_all(), {}

    def step(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        """Take actions (num_envs, 1); returns obs (num_envs, 1) float32, rewards (num_envs,) float64,
        terminated and truncated (num_envs,) bool, info {}."""
        if self._needs_reset:  # next-step autoreset
            if self._rngs[0] is None:
                raise RuntimeError("Call reset() before step().")
            return self._reset_all(), self._zeros.copy(), self._false.copy(), self._false.copy(), {}
        t = self._t
        a = np.asarray(actions).reshape(self.num_envs, -1)[:, 0].astype(np.float64)
        rewards = np.abs(a - self._targets[:, t])
        np.negative(rewards, out=rewards)
        self._t = t + 1
        done = self._t == EPISODE_LENGTH
        self._needs_reset = done
        terminated = (self._true if done else self._false).copy()
        return self._obs[:, t + 1 : t + 2].copy(), rewards, terminated, self._false.copy(), {}

    # Whole episodes (pbrl.evolution.whole_episodes): the observations are known from the reset, so the
    # policies act on all their windows in one compiled loop; the rewards follow with `step`'s
    # arithmetic in one call. The action space is unbounded: nothing is clipped.
    def play(self, policy, steps, obs_out, actions_out, rewards_out):
        check_play(self._needs_reset, self._t, steps, EPISODE_LENGTH)
        history = policy.spec.history
        padded = padded_history(self._obs[:, :1], history, steps)
        padded[:, history - 1 :, 0] = self._obs[:, :steps]
        _act_kernel(policy.params, policy.layout, policy.hidden, padded[..., 0], actions_out[..., 0])
        obs_out[...] = padded[:, history - 1 :]
        rewards = np.abs(actions_out[..., 0].astype(np.float64) - self._targets[:, :steps])
        np.negative(rewards, out=rewards)
        rewards_out[...] = rewards
        self._t = steps
        done = self._t == EPISODE_LENGTH
        self._needs_reset = done
        return (self._true if done else self._false).copy(), self._false.copy()

    def last_observation(self) -> np.ndarray:
        return self._obs[:, self._t : self._t + 1].copy()


@numba.njit(cache=True, nogil=True, boundscheck=False)
def _act_kernel(params, layout, hidden, padded, actions):  # pragma: no cover - compiled
    """actions[p, t] (N, steps) float32: policy p's action on its window padded[p, t : t + H]
    ((N, steps + H - 1), zero-padded observations, `padded_history`)."""
    n, steps = actions.shape
    width = padded.shape[1] - steps + 1  # H
    a = np.empty(1, dtype=np.float32)
    for p in range(n):
        row, obs = params[p], padded[p]
        for t in range(steps):
            forward_row(row, layout, obs[t : t + width], hidden, a)
            actions[p, t] = a[0]
