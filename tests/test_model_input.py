"""model.input: which observation each action is paired with in the return model's input.

The features are checked against hand-built episodes; the Copy Memory optima that decide the
choice (footnote 15's -1.0 with the paper's pairing, -1.25 with obs_action, the memoryless
optimum -1.25) are checked against the real env, derived from the pairings the code builds.
"""

from __future__ import annotations

import numpy as np
import pytest

from pbrl.models import model_input
from pbrl.tasks.copy_memory import CopyMemoryVecEnv


def _episode():
    """Two episodes, T = 3 steps, obs_dim 2, act_dim 1; the second ends after L = 2 steps."""
    obs = np.array([[[1, 2], [3, 4], [5, 6]], [[7, 8], [9, 10], [0, 0]]], dtype=np.float32)
    actions = np.array([[[0.1], [0.2], [0.3]], [[0.4], [0.5], [0.0]]], dtype=np.float32)
    final = np.array([[11, 12], [13, 14]], dtype=np.float32)  # O_3 of the first, O_2 (terminal) of the second
    return obs, actions, final, np.array([3, 2])


def test_paper_features_by_hand():
    x, lengths = model_input.features("paper", *_episode())
    want = np.array(
        [
            [[1, 2, 0], [3, 4, 0.1], [5, 6, 0.2], [11, 12, 0.3]],  # (O_0, 0), (O_1, A_0), (O_2, A_1), (O_3, A_2)
            [[7, 8, 0], [9, 10, 0.4], [13, 14, 0.5], [0, 0, 0]],  # (O_0, 0), (O_1, A_0), (O_2 terminal, A_1), padding
        ],
        dtype=np.float32,
    )
    assert x.dtype == np.float32 and x.shape == (2, 4, 3)
    np.testing.assert_array_equal(x, want)
    assert lengths.tolist() == [4, 3]


def test_obs_action_features_by_hand():
    obs, actions, final, lengths = _episode()
    x, lens = model_input.features("obs_action", obs, actions, final, lengths)
    np.testing.assert_array_equal(x[0], np.array([[1, 2, 0.1], [3, 4, 0.2], [5, 6, 0.3]], dtype=np.float32))
    assert lens.tolist() == [3, 2] and model_input.steps("obs_action", 3) == 3 and model_input.steps("paper", 3) == 4


def test_paper_input_needs_the_final_observation_and_a_known_mode():
    obs, actions, _, lengths = _episode()
    with pytest.raises(ValueError, match="final observation"):
        model_input.features("paper", obs, actions, None, lengths)
    with pytest.raises(ValueError, match="model.input='x'"):
        model_input.steps("x", 3)


# -- Copy Memory's optima --------------------------------------------------------------------------
N = 40_000  # episodes: the standard error of a mean return is below 0.002
GRID = np.linspace(0.0, 1.0, 5)  # candidate actions 0, 1/4, .., 1: neighbours differ in expected reward by >= 0.06


def _returns(actions_of) -> np.ndarray:
    """(N,) true returns of Copy Memory episodes (seeds 0..N-1) under actions_of(obs (N, 8)) -> (N, 7)."""
    env = CopyMemoryVecEnv(N)
    env.reset(seed=list(range(N)))
    obs = env._obs.copy()  # O_0..O_7 of every episode, drawn at reset
    actions = actions_of(obs).astype(np.float32)
    total = np.zeros(N)
    for t in range(7):
        _, r, *_ = env.step(actions[:, t : t + 1])
        total += r
    return total


@pytest.mark.slow
def test_scripted_policies_score_the_hand_derived_optima():
    zero_then_half = _returns(lambda o: np.where(np.arange(7) < 3, 0.0, 0.5)[None].repeat(N, 0))
    assert zero_then_half.mean() == pytest.approx(-1.0, abs=0.01)  # footnote 15: 1/2 in the second half
    memoryless = _returns(lambda o: np.where(o[:, :7] > 0, 0.0, 0.5))  # 0 on a random observation, 1/2 on a zero
    assert memoryless.mean() == pytest.approx(-1.25, abs=0.01)
    perfect = _returns(lambda o: np.concatenate([np.zeros((N, 3)), o[:, :4]], axis=1))
    assert perfect.max() == 0.0


def _best_per_step_policy(mode: str) -> np.ndarray:
    """The policy a per-step reward model (kernel size 1) steers the GA to, at its best.

    Its input at each step is one feature row as `model_input.features` builds it. The best such
    model predicts, for each row, the expected reward that row's action earns. Copy Memory's rows
    differ only in whether the observation is random or 0, so the model's reward is a function
    r(zero?, a); this fits it as the mean true reward per (zero?, action on the grid) from episodes
    with random grid actions, then returns the action each step's row makes best, (7,)."""
    rng = np.random.default_rng(0)
    env = CopyMemoryVecEnv(N)
    env.reset(seed=list(range(N)))
    obs = env._obs.copy()
    acts = GRID[rng.integers(0, len(GRID), size=(N, 7))].astype(np.float32)
    rewards = np.stack([env.step(acts[:, t : t + 1])[1] for t in range(7)], axis=1)
    x, _ = model_input.features(mode, obs[:, :7, None], acts[..., None], obs[:, 7:8], np.full(N, 7))
    # the row that holds A_t: row t (obs_action) or row t + 1 (paper); its observation decides the group
    row = np.arange(7) + (1 if mode == "paper" else 0)
    zero = x[:, row, 0] == 0  # (N, 7)
    fitted = np.full((2, len(GRID)), np.nan)
    for z in (False, True):
        for k, a in enumerate(GRID):
            picked = (zero == z) & (acts == np.float32(a))
            fitted[int(z), k] = rewards[picked].mean()
    # the model ranks actions by r(zero?, a); whether a step's row is zero is fixed by the task
    step_zero = zero[0]
    assert (zero == step_zero).all()
    return GRID[fitted[step_zero.astype(int)].argmax(axis=1)]


@pytest.mark.slow
@pytest.mark.parametrize(("mode", "optimum"), [("paper", -1.0), ("obs_action", -1.25)])
def test_a_per_step_model_can_reward_at_best_the_pairings_local_optimum(mode, optimum):
    policy = _best_per_step_policy(mode)
    want = [0, 0, 0, 0.5, 0.5, 0.5, 0.5] if mode == "paper" else [0, 0, 0, 0, 0.5, 0.5, 0.5]
    np.testing.assert_allclose(policy, want)
    assert _returns(lambda o: policy[None].repeat(N, 0)).mean() == pytest.approx(optimum, abs=0.01)
