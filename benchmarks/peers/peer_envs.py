"""pbrl's two built-in tasks as standalone gymnasium 0.29 environments, for the peer venv (no pbrl there).

The numbers are pbrl's (`pbrl/tasks/copy_memory.py`, `pbrl/tasks/pendulum_xy.py`) bit for bit: the same
reset distributions drawn from the same generator (`gymnasium.Env.reset(seed=s)` gives
``Generator(PCG64(SeedSequence(s)))``, in gymnasium 0.29 as in 1.x), the same observations (float32), rewards
(Python floats) and episode ends. tests/benchmarks/test_peers.py checks it against pbrl's envs on the same
seeds and actions (`equivalence.py` runs each side under its own interpreter).

- Copy Memory (paper eq. 3, 4): O_0..O_3 ~ U(0, 1), O_4..O_7 = 0; step t with action A_t gives
  R_{t+1} = -|A_t| for t < 3 and -|A_t - O_{t-3}| for t >= 3, with the targets taken from the float32
  observations; terminated after 7 steps. Observation (1,) float32 in [0, 1]; action (1,) float32, unbounded.
- Pendulum-xy: gymnasium's Pendulum-v1 without the angular velocity, observation (cos θ, sin θ) float32
  (computed in float64, rounded), reward -(angle_normalize(θ)² + 0.1 θ̇² + 0.001 u²) of the state before the
  update, u clipped to [-2, 2] in its own dtype; reset (θ, θ̇) ~ U(-(π, 1), (π, 1)) (options x_init, y_init as
  Pendulum-v1's). No time limit in the class: the registration adds TimeLimit(200), as pbrl's does.

Importing this module registers both ids with gymnasium (`ENV_IDS`), as ``import pbrl.tasks`` does pbrl's.
"""

from __future__ import annotations

from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces

ENV_IDS = {"copy_memory": "pbrl_peers/CopyMemory-v0", "pendulum_xy": "pbrl_peers/PendulumXY-v0"}
EPISODE_STEPS = {"copy_memory": 7, "pendulum_xy": 200}  # every episode has exactly this many steps

# Copy Memory
N_RANDOM = 4  # observations O_0..O_3 are random
COPY_STEPS = 7

# Pendulum-v1's constants (gymnasium/envs/classic_control/pendulum.py)
MAX_SPEED = 8.0
MAX_TORQUE = 2.0
DT = 0.05
G = 10.0
M = 1.0
L = 1.0
DEFAULT_X = np.pi
DEFAULT_Y = 1.0
PENDULUM_STEPS = 200


class CopyMemoryEnv(gymnasium.Env):
    """Copy Memory, one episode of 7 steps. Observation (1,) float32; action (1,) float32, unbounded."""

    metadata: dict[str, Any] = {"render_modes": []}

    def __init__(self, render_mode: str | None = None) -> None:
        self.render_mode = render_mode
        self.observation_space = spaces.Box(0.0, 1.0, (1,), np.float32)
        self.action_space = spaces.Box(-np.inf, np.inf, (1,), np.float32)
        self._obs = np.zeros(COPY_STEPS + 1, dtype=np.float32)
        self._targets = np.zeros(COPY_STEPS, dtype=np.float64)
        self._t = COPY_STEPS  # no episode running until reset

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        self._obs = np.zeros(COPY_STEPS + 1, dtype=np.float32)
        self._obs[:N_RANDOM] = self.np_random.uniform(0, 1, size=N_RANDOM)  # float64 draws rounded to float32
        self._targets = np.zeros(COPY_STEPS, dtype=np.float64)  # (0, 0, 0, O_0, .., O_3) from the float32 obs
        self._targets[COPY_STEPS - N_RANDOM :] = self._obs[:N_RANDOM]
        self._t = 0
        return self._obs[0:1].copy(), {}

    def step(self, action):
        t = self._t
        if t >= COPY_STEPS:
            raise RuntimeError("Episode is over; call reset() first.")
        a = float(np.asarray(action).reshape(-1)[0])
        reward = -abs(a - float(self._targets[t]))
        self._t = t + 1
        return self._obs[t + 1 : t + 2].copy(), reward, self._t == COPY_STEPS, False, {}


def _angle_normalize(x):
    return ((x + np.pi) % (2 * np.pi)) - np.pi


class PendulumXYEnv(gymnasium.Env):
    """Pendulum-v1 with θ̇ hidden. Observation (2,) float32 (cos θ, sin θ); action (1,) float32 in [-2, 2].
    ``state`` is (θ, θ̇) float64 as in gymnasium. The arithmetic is Pendulum-v1's, line for line."""

    metadata: dict[str, Any] = {"render_modes": [], "render_fps": 30}

    def __init__(self, render_mode: str | None = None) -> None:
        self.render_mode = render_mode
        self.observation_space = spaces.Box(-1.0, 1.0, (2,), np.float32)
        self.action_space = spaces.Box(-MAX_TORQUE, MAX_TORQUE, (1,), np.float32)
        self.state = np.zeros(2)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        if options is None:
            high = np.array([DEFAULT_X, DEFAULT_Y])
        else:
            x = float(options.get("x_init", DEFAULT_X))
            y = float(options.get("y_init", DEFAULT_Y))
            high = np.array([x, y])
        low = -high
        self.state = self.np_random.uniform(low=low, high=high)
        return self._get_obs(), {}

    def step(self, u):
        th, thdot = self.state  # numpy float64 scalars
        u = np.clip(u, -MAX_TORQUE, MAX_TORQUE)[0]  # keeps the action's dtype (float32 from SB3)
        costs = _angle_normalize(th) ** 2 + 0.1 * thdot**2 + 0.001 * (u**2)
        newthdot = thdot + (3 * G / (2 * L) * np.sin(th) + 3.0 / (M * L**2) * u) * DT
        newthdot = np.clip(newthdot, -MAX_SPEED, MAX_SPEED)
        newth = th + newthdot * DT
        self.state = np.array([newth, newthdot])
        return self._get_obs(), float(-costs), False, False, {}

    def _get_obs(self) -> np.ndarray:
        theta = self.state[0]
        return np.array([np.cos(theta), np.sin(theta)], dtype=np.float32)


if ENV_IDS["copy_memory"] not in gymnasium.registry:
    gymnasium.register(id=ENV_IDS["copy_memory"], entry_point=CopyMemoryEnv)
if ENV_IDS["pendulum_xy"] not in gymnasium.registry:
    gymnasium.register(id=ENV_IDS["pendulum_xy"], entry_point=PendulumXYEnv, max_episode_steps=PENDULUM_STEPS)
