"""POPGym's PositionOnlyPendulum against our Pendulum-xy, step for step (issue 13's cross-check).

Same reset seed, same torques: the same observations [cos θ, sin θ] and states (θ, θ̇), and POPGym's
reward is the affine map r_popgym = (r + 8.1368022) / (8.1368022 · 200) of ours (its
`reward_transform`: Pendulum's reward range [-16.2736044, 0] shifted and scaled to [-1, 1], divided
by the episode length 200).
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

popgym = pytest.importorskip("popgym", reason="POPGym is optional: pip install -e '.[popgym]'")

from pbrl.tasks import ENV_IDS

HALF_RANGE = 16.2736044 / 2
LENGTH = 200


@pytest.mark.parametrize("seed", [0, 7, 12345])
def test_position_only_pendulum_matches_pendulum_xy(seed):
    theirs = gym.make("popgym-PositionOnlyPendulumEasy-v0")
    ours = gym.make(ENV_IDS["pendulum_xy"])
    torques = (
        np.random.default_rng(seed).uniform(-3.0, 3.0, size=(LENGTH, 1)).astype(np.float32)
    )  # beyond ±2: clipping too
    o_theirs, _ = theirs.reset(seed=seed)
    o_ours, _ = ours.reset(seed=seed)
    np.testing.assert_array_equal(o_theirs, o_ours)
    for t in range(LENGTH):
        o_theirs, r_theirs, term_t, trunc_t, _ = theirs.step(torques[t])
        o_ours, r_ours, term_o, trunc_o, _ = ours.step(torques[t])
        np.testing.assert_array_equal(o_theirs, o_ours, err_msg=f"step {t}")
        state = theirs.unwrapped.get_state()  # [cos θ, sin θ, θ̇] after the step
        th, thdot = ours.unwrapped.state
        np.testing.assert_array_equal(state, np.array([np.cos(th), np.sin(th), thdot], dtype=np.float32))
        assert r_theirs == pytest.approx((r_ours + HALF_RANGE) / (HALF_RANGE * LENGTH), rel=1e-12, abs=1e-15)
        assert not term_t and not term_o
        assert trunc_t == trunc_o == (t == LENGTH - 1)
