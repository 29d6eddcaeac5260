"""Population-batched episodes: every policy plays one episode, one batch of episodes per call.

Gymnasium sits at the edge: the vector env steps all N episodes in one call; the policies'
forward pass is one compiled call for all of them (`pbrl.evolution.policy.BatchForward`). Per-step arrays
are float32, returns float64.

Envs of `pbrl.tasks` play whole episodes in one compiled loop instead (`pbrl.evolution.whole_episodes`):
the same numbers as the ``env.step`` loop; any other vector env goes through ``env.step``.

Any other env (gymnasium's vector envs over `pbrl.tasks.gym_task` envs): episodes may end early.
Each episode's arrays stop at its own last step (`Episodes.lengths`), the rest of the T rows is
zero padding; a finished sub-env is still stepped with the others (gymnasium autoresets it), but
nothing it does afterwards is kept, and the loop ends when the last episode has ended. A Discrete
action space: the policy outputs one logit per action, the env gets the argmax, and `actions`
holds it one-hot.
"""

from __future__ import annotations

from dataclasses import dataclass

import gymnasium as gym
import numpy as np
from numpy.lib.stride_tricks import as_strided

from pbrl.evolution.policy import BatchForward, PolicySpec
from pbrl.evolution.whole_episodes import WholeEpisodes


@dataclass
class Episodes:
    """N episodes of T steps."""

    obs: np.ndarray  # (N, T, obs_dim) float32: O_t, the observation A_t was chosen on
    actions: (
        np.ndarray
    )  # (N, T, act_dim) float32, clipped to the action space as the env applies them (Discrete: one-hot)
    rewards: np.ndarray  # (N, T) float32: R_{t+1}
    seeds: np.ndarray  # (N,) int64 reset seeds
    lengths: np.ndarray | None = None  # (N,) int64 steps of each episode (None: all T); rows past it are zeros
    final_obs: np.ndarray | None = (
        None  # (N, obs_dim) float32: O_L, the observation episode i's last action led to (terminal or truncated)
    )

    def __post_init__(self):
        if self.lengths is None:
            self.lengths = np.full(self.obs.shape[0], self.obs.shape[1], dtype=np.int64)

    def take(self, rows: slice) -> Episodes:
        """The episodes of `rows` (views, not copies)."""
        final_obs = None if self.final_obs is None else self.final_obs[rows]
        return Episodes(
            self.obs[rows], self.actions[rows], self.rewards[rows], self.seeds[rows], self.lengths[rows], final_obs
        )

    @property
    def returns(self) -> np.ndarray:
        """(N,) float64 true returns: rewards accumulated in float64."""
        return self.rewards.sum(axis=1, dtype=np.float64)


def rollout(env: gym.vector.VectorEnv, spec: PolicySpec, params: np.ndarray, seeds: np.ndarray, steps: int) -> Episodes:
    """Run policy i (params[i], (N, D)) for one episode from reset seed seeds[i] in sub-env i."""
    n, h, d = params.shape[0], spec.history, spec.obs_dim
    assert env.num_envs == n, f"vector env has {env.num_envs} sub-envs, population batch is {n}"
    policy = BatchForward(spec, params)
    actions = np.empty((n, steps, spec.act_dim), dtype=np.float32)
    rewards = np.empty((n, steps), dtype=np.float32)
    obs, _ = env.reset(seed=[int(s) for s in seeds])
    seeds = np.asarray(seeds, dtype=np.int64)
    if isinstance(env, WholeEpisodes):
        observations = np.empty((n, steps, d), dtype=np.float32)
        terminated, truncated = env.play(policy, steps, observations, actions, rewards)
        assert np.logical_or(terminated, truncated).all(), f"episodes did not end after {steps} steps"
        return Episodes(observations, actions, rewards, seeds, final_obs=env.last_observation())
    # Observation history, zero-padded so that the window at step t is padded[:, t : t + H].
    padded = np.zeros((n, steps + h - 1, d), dtype=np.float32)
    # windows[t] is the policies' input at step t, padded[:, t : t + H] as (N, 1, H * obs_dim).
    s_n, s_t, s_x = padded.strides
    windows = as_strided(padded, shape=(steps, n, 1, h * d), strides=(s_t, s_n, 0, s_x), writeable=False)
    padded[:, h - 1] = obs
    act = _actor(env.single_action_space, spec, policy, windows, actions)
    return _step_loop(env, padded, actions, rewards, seeds, steps, h, act)


def _actor(space: gym.Space, spec: PolicySpec, policy: BatchForward, windows: np.ndarray, actions: np.ndarray):
    """act(t): the policies' actions at step t, written into actions[:, t], and what the env gets.

    Box: the outputs, clipped where the space is bounded. Discrete(n): act_dim = n logits, the env
    gets the argmax (the first of equal logits), `actions` holds it one-hot."""
    if isinstance(space, gym.spaces.Discrete):
        assert spec.act_dim == space.n, f"policy has {spec.act_dim} outputs, the action space {space}"
        rows = np.arange(actions.shape[0])

        def act(t: int) -> np.ndarray:
            choice = policy(windows[t])[:, 0].argmax(axis=1)
            actions[:, t] = 0.0
            actions[rows, t, choice] = 1.0
            return choice + int(space.start)

        return act
    low, high = space.low, space.high
    bounded = bool(np.isfinite(low).all() and np.isfinite(high).all())
    return lambda t: _act(policy(windows[t]), actions[:, t], bounded, low, high)


def _step_loop(env, padded, actions, rewards, seeds, steps: int, h: int, act) -> Episodes:
    """The plain ``env.step`` loop; act(t) writes the episodes' actions at step t into actions[:, t]
    and returns what the env gets. Episodes may end before `steps`: lengths, zero padding."""
    n = padded.shape[0]
    mode = env.metadata.get("autoreset_mode", gym.vector.AutoresetMode.NEXT_STEP)
    if mode != gym.vector.AutoresetMode.NEXT_STEP:  # the final observation is read off the step that ends an episode
        raise ValueError(
            f"vector env with autoreset mode {mode}: pbrl's rollout needs next-step autoreset (gymnasium's default)"
        )
    active = np.ones(n, dtype=bool)
    lengths = np.full(n, steps, dtype=np.int64)
    final = np.zeros((n, padded.shape[2]), dtype=np.float32)
    for t in range(steps):
        a = act(t)
        obs, r, terminated, truncated, _ = env.step(a)
        rewards[:, t] = np.where(active, r, 0.0)
        actions[~active, t] = 0.0
        ended = active & np.logical_or(terminated, truncated)
        lengths[ended] = t + 1
        final[ended] = obs[ended]  # next-step autoreset: the step that ends an episode returns its final observation
        active &= ~ended
        if not active.any():
            actions[:, t + 1 :] = 0.0
            rewards[:, t + 1 :] = 0.0
            break
        if t + 1 < steps:
            padded[:, t + h] = np.where(active[:, None], obs, 0.0)
    assert not active.any(), f"episodes did not end after {steps} steps"
    return Episodes(padded[:, h - 1 :].copy(), actions, rewards, np.asarray(seeds, dtype=np.int64), lengths, final)


def _act(out: np.ndarray, a: np.ndarray, bounded: bool, low: np.ndarray, high: np.ndarray) -> np.ndarray:
    """The policies' outputs (N, 1, act_dim), clipped to the action space where it is bounded, into a."""
    if bounded:
        np.maximum(out[:, 0], low, out=a)
        np.minimum(a, high, out=a)
    else:
        a[...] = out[:, 0]
    return a
