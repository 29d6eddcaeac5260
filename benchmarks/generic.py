"""Cost per generation of the generic gymnasium path (`task=gym`) against the native one, on Pendulum-xy.

    python -m benchmarks.generic [--generations 40] [--conditions true_return return_model] [--async]

The generic task is gymnasium's own Pendulum-v1 seen through `task.observe=[0,1]` ([cos θ, sin θ])
with Pendulum-xy's Table 1 sizes, so both runs compute the same episodes (the rollouts are equal bit
for bit, tests/test_rollout.py) and differ only in how the envs are stepped: the native batched
numpy env with its compiled whole-episode fast path against gymnasium's SyncVectorEnv (or AsyncVectorEnv) of 32
wrapped envs, one `step` call per step. Runs go to a temporary folder; one torch thread.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
GENERIC = [
    "task=gym",
    "task.env_id=Pendulum-v1",
    "task.name=pendulum_v1_generic",
    "task.observe=[0,1]",
    "task.hidden=[32,64]",
    "task.sigma=0.1",
    "task.history=8",
    "task.return_model.channels=12",
    "task.return_model.levels=3",
    "task.reward_model.channels=32",
]


def compose(overrides: list[str]):
    from hydra import compose as hydra_compose
    from hydra import initialize_config_dir
    from omegaconf import OmegaConf

    from pipelines.config_store import register

    register()
    with initialize_config_dir(version_base="1.3", config_dir=str(ROOT / "conf")):
        return OmegaConf.to_object(hydra_compose(config_name="train", overrides=["log.progress=false", *overrides]))


def timed(overrides: list[str], generations: int) -> dict:
    from pbrl.loop import run

    cfg = compose([*overrides, f"budget.episodes={32 * generations}"])
    with tempfile.TemporaryDirectory() as tmp:
        start, cpu = time.perf_counter(), time.process_time()
        summary = run(cfg, Path(tmp) / "job")
        wall, cpu = time.perf_counter() - start, time.process_time() - cpu
    return {
        "generations": summary.generations,
        "ms_per_generation": 1e3 * wall / summary.generations,
        "cpu_ms_per_generation": 1e3 * cpu / summary.generations,
        "mean_best8": summary.mean_best8,
    }


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m benchmarks.generic", description=__doc__.split("\n")[0])
    p.add_argument("--generations", type=int, default=40)
    p.add_argument("--conditions", nargs="+", default=["true_return", "return_model"])
    p.add_argument("--async", dest="async_", action="store_true", help="also gymnasium's AsyncVectorEnv")
    p.add_argument("--json", type=Path, help="write the results here")
    args = p.parse_args(argv)
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    rows = []
    for condition in args.conditions:
        for overrides in (["task=pendulum_xy"], GENERIC):  # warm-up: imports, first calls
            timed([*overrides, f"condition={condition}"], 1)
        paths = [("native", ["task=pendulum_xy"]), ("generic sync", GENERIC)]
        if args.async_:
            paths.append(("generic async", [*GENERIC, "task.vector=async"]))
        for name, overrides in paths:
            r = timed([*overrides, f"condition={condition}"], args.generations)
            rows.append({"condition": condition, "path": name, **r})
            print(
                f"{condition:13s} {name:14s} {r['ms_per_generation']:8.1f} ms/gen  (CPU {r['cpu_ms_per_generation']:.1f})  "
                f"mean-of-best-8 {r['mean_best8']:.2f}",
                flush=True,
            )
    if args.json:
        args.json.write_text(json.dumps(rows, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
