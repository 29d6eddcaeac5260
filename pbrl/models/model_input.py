"""What the return model reads of an episode: which observation each action is paired with.

The paper (section 2.1) writes a trajectory as O_0, A_0, R_1, O_1, A_1, R_2, ..., O_T: the reward
R_{t+1} and the observation O_{t+1} follow the action A_t. It does not say how the TCN's per-step
input pairs them; its footnote 15 decides it. `model.input`:

  paper       T + 1 steps: x_0 = (O_0, 0), x_t = (O_t, A_{t-1}) for t = 1..T. Every observation with
              the action that led to it, the final observation O_T included (the default).
  obs_action  T steps: x_t = (O_t, A_t), each action with the observation it was chosen on (pbrl's
              input before schema version 3; logs of versions 1 and 2 were trained on it).

Why it matters (docs "The method as implemented" derives it in full): in Copy Memory A_3's reward
is -|A_3 - O_0|. With obs_action a per-step model (kernel size 1) sees A_3 beside a random O_3, as
it sees A_0..A_2 (target 0), so the most it can reward is 0 at A_0..A_3 and 1/2 at A_4..A_6: -1.25,
the memoryless optimum. With paper it sees A_3 beside O_4 = 0, as it sees A_4..A_6, and the most it
can reward is 1/2 at A_3..A_6: exactly -1.0, footnote 15's value.

Both pairings have obs_dim + act_dim channels, so Table 1's parameter counts hold for either.
Episodes that end early (a gymnasium task's termination) have L < T steps: the paper input's
rows are x_0..x_L (O_L the terminal observation), padded with zeros to T + 1 rows, and its
length is L + 1; the model masks the padding as before.
"""

from __future__ import annotations

import numpy as np

from pbrl.config.choices import MODEL_INPUTS as INPUTS

LEGACY = "obs_action"  # what logs of schema versions 1 and 2 (no final observation) were trained on


def steps(mode: str, episode_steps: int) -> int:
    """The model's input length for episodes of `episode_steps` actions."""
    _check(mode)
    return episode_steps + 1 if mode == "paper" else episode_steps


def features(
    mode: str, obs: np.ndarray, actions: np.ndarray, final_obs: np.ndarray | None, lengths: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """obs (N, T, obs_dim) O_0..O_{T-1}, actions (N, T, act_dim) A_0..A_{T-1}, final_obs (N, obs_dim)
    O_L of each episode (L = lengths[i] <= T; unused by obs_action), lengths (N,) int64 ->
    (features (N, T', obs_dim + act_dim) float32, their lengths (N,) int64), T' = steps(mode, T).
    Rows past an episode's length are zeros."""
    _check(mode)
    lengths = np.asarray(lengths, dtype=np.int64)
    if mode == "obs_action":
        return np.concatenate([obs, actions], axis=2), lengths
    if final_obs is None:
        raise ValueError(
            "model.input=paper needs each episode's final observation (logs of schema version 3 and later)"
        )
    n, t, d = obs.shape
    x = np.zeros((n, t + 1, d + actions.shape[2]), dtype=np.float32)
    x[:, :t, :d] = obs  # O_0..O_{T-1} at rows 0..T-1
    x[:, 1:, d:] = actions  # A_{t-1} at row t
    rows = np.arange(n)
    x[rows, lengths, :d] = final_obs  # O_L at row L (L = T: the last row); past it, the zero padding stays
    return x, lengths + 1


def _check(mode: str) -> None:
    if mode not in INPUTS:
        raise ValueError(f"model.input={mode!r}; allowed: {', '.join(INPUTS)}")


def of_episodes(mode: str, eps) -> tuple[np.ndarray, np.ndarray]:
    """`features` of a batch of `pbrl.evolution.rollout.Episodes` (anything with obs, actions,
    final_obs and lengths): (N, T', obs_dim + act_dim) float32 and (N,) int64."""
    return features(mode, eps.obs, eps.actions, eps.final_obs, eps.lengths)
