"""A fast path for whole lockstep episodes, beside the gymnasium API.

`pbrl.rollout` runs every sub-env of a vector env for exactly one episode of a known length, in
lockstep, and never needs a reward before the episode ends. A vector env that also derives from
`LockstepEpisodes` lets it skip most of ``step``'s per-call work:

    obs, _ = env.reset(seed=seeds)
    env.begin(steps)                           # right after reset
    for t in range(steps):
        env.advance(actions[:, t], obs_out)    # O_{t+1} written into obs_out (N, obs_dim), any strides
    terminated, truncated = env.end(actions, rewards_out)  # R_1 .. R_T into rewards_out (N, T)

The actions must lie in the action space (`pbrl.rollout` clips them to it), so an env whose own
clipping is the action space's need not clip again; `end` gets all of them, (N, T, act_dim), to
compute the rewards, which nothing reads before the episode ends, in one go.

The numbers are those of ``steps`` calls to ``step`` bit for bit (the env tests check it), and
afterwards the env is in the state those calls would leave it in (next-step autoreset included).
"""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np


class LockstepEpisodes(ABC):
    @abstractmethod
    def begin(self, steps: int) -> None:
        """Start a lockstep episode of `steps` steps; only right after reset."""

    @abstractmethod
    def advance(self, actions: np.ndarray, obs_out: np.ndarray) -> None:
        """Apply actions (N, act_dim), inside the action space; write the next observations into
        obs_out (N, obs_dim)."""

    @abstractmethod
    def end(self, actions: np.ndarray, rewards_out: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Given the episode's actions (N, steps, act_dim) as passed to `advance`, write its rewards
        into rewards_out (N, steps), cast to its dtype; return the terminated and truncated flags
        (N,) bool of the last step."""


def check_begin(needs_reset: bool, t: int, steps: int, limit: int) -> None:
    if needs_reset or t != 0:
        raise RuntimeError("begin() must come right after reset().")
    if not 1 <= steps <= limit:
        raise ValueError(f"a lockstep episode has 1 to {limit} steps, not {steps}")
