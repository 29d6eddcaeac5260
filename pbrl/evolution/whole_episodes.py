"""A fast path for whole episodes, beside the gymnasium API: one compiled loop per episode batch.

`pbrl.evolution.rollout` runs every sub-env of a vector env for exactly one episode of a known length with
one policy each. A vector env that also derives from `WholeEpisodes` plays all of them in one
call right after reset, the policies' forward pass (`pbrl.evolution.policy.forward_row`) and its own
dynamics inside one compiled loop over the steps, instead of a dozen numpy calls per step:

    obs, _ = env.reset(seed=seeds)
    terminated, truncated = env.play(policy, steps, obs_out, actions_out, rewards_out)
    final = env.last_observation()  # (N, obs_dim): O_T, what the last `step` would have returned

policy: a `pbrl.evolution.policy.BatchForward` (its parameter rows, layout and scratch); obs_out (N, T,
obs_dim) float32 gets O_0 .. O_{T-1} (O_0 from the reset), actions_out (N, T, act_dim) the actions
as applied, clipped to the env's action space where it is bounded (as `pbrl.evolution.rollout` clips them
on the ``env.step`` path), and rewards_out (N, T) R_1 .. R_T, cast to its dtype.

The numbers are those of the plain loop (`pbrl.evolution.rollout` over ``env.step`` with the same policy)
bit for bit, and afterwards the env is in the state that loop would leave it in (next-step
autoreset included); tests/test_rollout.py and the env tests check both.
"""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np


class WholeEpisodes(ABC):
    @abstractmethod
    def play(
        self, policy, steps: int, obs_out: np.ndarray, actions_out: np.ndarray, rewards_out: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Play one episode of `steps` steps in every sub-env, policy p in sub-env p; return the
        terminated and truncated flags (N,) bool of the last step."""

    @abstractmethod
    def last_observation(self) -> np.ndarray:
        """(N, obs_dim) float32: the observation the last step played led to (after `play`, the
        episodes' final observation O_T), bit for bit what ``step`` returned with it."""


def check_play(needs_reset: bool, t: int, steps: int, limit: int) -> None:
    if needs_reset or t != 0:
        raise RuntimeError("play() must come right after reset().")
    if not 1 <= steps <= limit:
        raise ValueError(f"a whole episode has 1 to {limit} steps, not {steps}")


def padded_history(obs0: np.ndarray, history: int, steps: int) -> np.ndarray:
    """(N, steps + history - 1, obs_dim) float32 zeros, but for row history - 1 = O_0 (obs0 (N, obs_dim)):
    each policy's observations zero-padded at the start, so that its input at step t is rows
    t .. t + history - 1, flattened (oldest first); rows history - 1 .. are O_0 .. O_{steps-1}."""
    n, d = obs0.shape
    padded = np.zeros((n, steps + history - 1, d), dtype=np.float32)
    padded[:, history - 1] = obs0
    return padded
