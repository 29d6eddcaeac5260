"""One Pendulum-xy generation's rollouts: pbrl's against the straightforward gymnasium step loop."""

from __future__ import annotations

import statistics
import time
from collections import deque

STEP_LOOP = {
    "episodes": 32,
    "steps": 200,
    "history": 8,
    "hidden": (32, 64),
}  # one Pendulum-xy generation's training episodes


def _pendulum_population(seed: int):
    """The policies and reset seeds both rollouts play: PolicySpec, params (32, 2721), seeds (32,)."""
    from pbrl import rng as rngs
    from pbrl.evolution.policy import PolicySpec, init_population

    n = STEP_LOOP["episodes"]
    spec = PolicySpec(obs_dim=2, act_dim=1, history=STEP_LOOP["history"], hidden=STEP_LOOP["hidden"])
    streams = rngs.streams(seed)
    params = init_population(spec, n, streams["policy_init"])
    return spec, params, rngs.reset_seeds(streams["train_seeds"], n)


def step_loop(repeats: int, seed: int = 0) -> dict:
    """The step-loop generation, written the straightforward way: gymnasium.make("Pendulum-v1")
    under an ObservationWrapper that drops the velocity, 32 episodes one after another, one
    `env.step` and one small torch MLP forward (the policy's weights) per step. Wall seconds of
    each of `repeats` generations, and the returns (32,)."""
    import gymnasium as gym
    import numpy as np
    import torch

    torch.set_num_threads(1)
    spec, params, seeds = _pendulum_population(seed)
    n, steps, history = STEP_LOOP["episodes"], STEP_LOOP["steps"], STEP_LOOP["history"]

    class HideVelocity(gym.ObservationWrapper):
        """Pendulum-v1 with the angular velocity removed: [cos θ, sin θ]."""

        def __init__(self, env):
            super().__init__(env)
            self.observation_space = gym.spaces.Box(-1.0, 1.0, (2,), np.float32)

        def observation(self, observation):
            return observation[:2]

    def mlp(row: np.ndarray) -> torch.nn.Module:
        layers = []
        for i, (w, b, fan_in, fan_out) in enumerate(spec.layout):
            linear = torch.nn.Linear(fan_in, fan_out)
            with torch.no_grad():
                linear.weight.copy_(torch.from_numpy(row[w:b].reshape(fan_in, fan_out).T.copy()))
                linear.bias.copy_(torch.from_numpy(row[b : b + fan_out]))
            layers.append(linear)
            if i < len(spec.layout) - 1:
                layers.append(torch.nn.ReLU())
        return torch.nn.Sequential(*layers)

    policies = [mlp(params[i]) for i in range(n)]
    base_env = HideVelocity(gym.make("Pendulum-v1"))
    low, high = base_env.action_space.low, base_env.action_space.high

    def generation() -> np.ndarray:
        returns = np.zeros(n)
        for i in range(n):  # 32 episodes one after another
            obs, _ = base_env.reset(seed=int(seeds[i]))
            window = deque([np.zeros(2, np.float32)] * history, maxlen=history)
            for _ in range(steps):
                window.append(obs)
                with torch.no_grad():
                    action = policies[i](torch.from_numpy(np.concatenate(window))).numpy()
                obs, reward, terminated, truncated, _ = base_env.step(np.clip(action, low, high))
                returns[i] += reward
        return returns

    obs, _ = base_env.reset(seed=0)  # warm-up: torch's and gymnasium's first calls stay out of the timings
    with torch.no_grad():
        policies[0](torch.zeros(2 * history))
    base_env.step(np.zeros(1, np.float32))
    times, returns = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        returns = generation()
        times.append(time.perf_counter() - t0)
    base_env.close()
    return {
        "s": times,
        "returns": returns.tolist(),
        **{k: list(v) if isinstance(v, tuple) else v for k, v in STEP_LOOP.items()},
    }


def rollout_comparison(ours_repeats: int, baseline_repeats: int, seed: int = 0) -> dict:
    import gymnasium as gym
    import numpy as np
    import torch

    import pbrl.tasks  # noqa: F401  (registers the envs)
    from pbrl.evolution.rollout import rollout

    torch.set_num_threads(1)
    spec, params, seeds = _pendulum_population(seed)
    n, steps = STEP_LOOP["episodes"], STEP_LOOP["steps"]
    env = gym.make_vec("pbrl/PendulumXY-v0", num_envs=n, vectorization_mode="vector_entry_point")
    ours, ours_returns = [], None
    for _ in range(ours_repeats):
        t0 = time.perf_counter()
        eps = rollout(env, spec, params, seeds, steps)
        ours.append(time.perf_counter() - t0)
        ours_returns = eps.returns
    env.close()

    base = step_loop(baseline_repeats, seed)
    base_returns = np.array(base["returns"])
    ours_s, base_s = statistics.median(ours), statistics.median(base["s"])
    return {
        "episodes": n,
        "steps": steps,
        "policy": "H 8, hidden 32-64 (2721 weights)",
        "ours_s": ours,
        "baseline_s": base["s"],
        "ours_median_s": ours_s,
        "baseline_median_s": base_s,
        "speedup": base_s / ours_s,
        # The baseline computes the same episodes (torch's float32 MLP instead of pbrl's compiled one):
        "max_abs_return_difference": float(np.max(np.abs(ours_returns - base_returns))),
        "mean_abs_return": float(np.mean(np.abs(ours_returns))),
    }
