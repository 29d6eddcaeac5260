"""Play fixed action sequences from fixed reset seeds in one side's env and save what came back.

    <pbrl venv>/python benchmarks/peers/equivalence.py --side pbrl --task copy_memory --inputs in.npz --out pbrl.npz
    benchmarks/peers/.venv/bin/python benchmarks/peers/equivalence.py --side peer ... --out peer.npz

``in.npz`` holds ``seeds`` (K,) int64 and ``actions`` (K, T, act_dim) (any float dtype: they reach the env as
they are). Episode k is reset with seeds[k] and given actions[k] step by step. The output has, per episode,
``obs`` (K, T + 1, obs_dim) float32 (the reset's first), ``rewards`` (K, T) float64 (the Python floats the single
env returns), ``terminated`` and ``truncated`` (K, T) bool. The pbrl side also plays all K episodes at once in
pbrl's batched vector env and saves the same arrays with a ``vec_`` prefix (rewards as that env returns them).
tests/benchmarks/test_peers.py compares the files with np.array_equal.

The pbrl side imports pbrl from this checkout (the repository root goes first on sys.path); the peer side
imports only `peer_envs` beside this file (gymnasium 0.29, numpy).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]


def _make_single(side: str, task: str):
    import gymnasium

    if side == "pbrl":
        sys.path.insert(0, str(ROOT))
        from pbrl.tasks import ENV_IDS
    else:
        sys.path.insert(0, str(HERE))
        from peer_envs import ENV_IDS
    return gymnasium.make(ENV_IDS[task])


def play_single(env, seeds: np.ndarray, actions: np.ndarray) -> dict[str, np.ndarray]:
    k, t = actions.shape[:2]
    obs0, _ = env.reset(seed=int(seeds[0]))
    obs = np.zeros((k, t + 1) + obs0.shape, dtype=obs0.dtype)
    rewards = np.zeros((k, t), dtype=np.float64)
    terminated = np.zeros((k, t), dtype=bool)
    truncated = np.zeros((k, t), dtype=bool)
    for i in range(k):
        o, _ = env.reset(seed=int(seeds[i]))
        obs[i, 0] = o
        for s in range(t):
            o, r, term, trunc, _ = env.step(actions[i, s])
            assert isinstance(r, float), f"reward {r!r} is a {type(r).__name__}, not a Python float"
            obs[i, s + 1], rewards[i, s], terminated[i, s], truncated[i, s] = o, r, term, trunc
            if (term or trunc) and s + 1 < t:
                raise ValueError(f"episode {i} ended after {s + 1} of {t} steps")
    return {"obs": obs, "rewards": rewards, "terminated": terminated, "truncated": truncated}


def play_vec(task: str, seeds: np.ndarray, actions: np.ndarray) -> dict[str, np.ndarray]:
    """pbrl's batched env (what pbrl's GA plays), K sub-envs in lockstep."""
    import gymnasium

    from pbrl.tasks import ENV_IDS

    k, t = actions.shape[:2]
    env = gymnasium.make_vec(ENV_IDS[task], num_envs=k, vectorization_mode="vector_entry_point")
    o, _ = env.reset(seed=[int(s) for s in seeds])
    obs, rewards, terminated, truncated = [o], [], [], []
    for s in range(t):
        o, r, term, trunc, _ = env.step(actions[:, s])
        obs.append(o)
        rewards.append(r)
        terminated.append(term)
        truncated.append(trunc)
    return {
        "vec_obs": np.stack(obs, axis=1),
        "vec_rewards": np.stack(rewards, axis=1),
        "vec_terminated": np.stack(terminated, axis=1),
        "vec_truncated": np.stack(truncated, axis=1),
    }


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--side", choices=("pbrl", "peer"), required=True)
    p.add_argument("--task", choices=("copy_memory", "pendulum_xy"), required=True)
    p.add_argument("--inputs", type=Path, required=True, help="npz with seeds (K,) and actions (K, T, act_dim)")
    p.add_argument("--out", type=Path, required=True)
    args = p.parse_args(argv)
    with np.load(args.inputs) as f:
        seeds, actions = f["seeds"], f["actions"]
    out = play_single(_make_single(args.side, args.task), seeds, actions)
    if args.side == "pbrl":
        out.update(play_vec(args.task, seeds, actions))
    import gymnasium

    out["gymnasium_version"] = np.array(gymnasium.__version__)
    out["numpy_version"] = np.array(np.__version__)
    np.savez(args.out, **out)


if __name__ == "__main__":
    main()
