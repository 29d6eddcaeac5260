"""The targets table (issue 14): pbrl's generations against the straightforward step loop, Copy
Memory's seconds per 100k, logging overhead, flat memory, the TCN's GFLOP/s; and the projected grid."""

from __future__ import annotations

from benchmarks.speed.common import PER_100K
from benchmarks.speed.model import model_throughput
from benchmarks.speed.rollouts import step_loop
from benchmarks.speed.runs import timed_run

TARGET_JOBS = (  # (key, task, condition) of the generation timings
    ("true_return_generation", "pendulum_xy", "true_return"),
    ("return_model_generation", "pendulum_xy", "return_model"),
    ("reward_model_generation", "pendulum_xy", "reward_model"),
    ("copy_memory_return_model", "copy_memory", "return_model"),
)
MODEL_JOBS = (("pendulum_xy", "return_model"), ("pendulum_xy", "reward_model"))
GOALS = {  # key -> (comparison, goal)
    "true_return_generation": (">=", 100.0),
    "return_model_generation": (">=", 14.0),
    "reward_model_generation": (">=", 14.0),
    "copy_memory_return_model": ("<=", 20.0),
    "logging": ("<=", 5.0),
    "memory": ("<=", 5.0),
}


def measure_targets(
    tasks: list[str],
    generations: dict[str, int],
    rounds: int,
    calls: int,
    step_loop_repeats: int,
    logging: list[dict],
    memory: list[dict],
) -> dict:
    """The measurements target_rows reads: each generation timing and model pass `rounds` times
    (the fastest kept, so a slow moment of the machine drops out), `step_loop_repeats` step-loop
    generations per round (the fastest kept); logging and memory as measured before."""
    runs = {key: [] for key, task, _ in TARGET_JOBS if task in tasks}
    model = {f"{task}/{condition}": [] for task, condition in MODEL_JOBS if task in tasks}
    loop = []
    for r in range(rounds):
        for key, task, condition in TARGET_JOBS:
            if key in runs:
                runs[key].append(timed_run(task, condition, generations[task]))
        for task, condition in MODEL_JOBS:
            if f"{task}/{condition}" in model:
                model[f"{task}/{condition}"].append(model_throughput(task, condition, calls=calls, repeats=2))
        if step_loop_repeats:
            loop += step_loop(step_loop_repeats)["s"]
        print(f"targets: round {r + 1} of {rounds} done", flush=True)
    return {
        "step_loop_ms": 1e3 * min(loop) if loop else None,
        "runs": {key: min(v, key=lambda x: x["wall_s"]) for key, v in runs.items()},
        "model": {key: fastest_model(v) for key, v in model.items()},
        "logging": logging,
        "memory": memory,
    }


def fastest_model(results: list[dict]) -> dict:
    """Per pass, the fastest call of several model_throughput results (and its GEMM reference)."""
    best = dict(results[0])
    for name in ("train", "predict"):
        best[name] = min((r[name] for r in results), key=lambda x: x["ms"])
    best["large_gemm_gflops"] = max(r["large_gemm_gflops"] for r in results)
    return best


def target_rows(measured: dict) -> list[dict]:
    """The targets table from the measurements: {"step_loop_ms": float, "runs": {key: timed_run
    result}, "logging": [logging_overhead result], "memory": [peak_memory result], "model": {"task/condition":
    model_throughput result}}. A row: target, key, unit, value, goal, met (None: a report without a
    goal), detail."""

    def row(target, key, unit, value, detail: str) -> dict:
        op, goal = GOALS[key] if key in GOALS else (None, None)
        met = None if op is None or value is None else (value >= goal if op == ">=" else value <= goal)
        return {
            "target": target,
            "key": key,
            "unit": unit,
            "value": value,
            "goal": f"{op} {goal:g}" if op else "",
            "met": met,
            "detail": detail,
        }

    rows, step_ms = [], measured.get("step_loop_ms")
    for key, task, condition in TARGET_JOBS:
        r = measured["runs"].get(key)
        if not r:
            continue
        per_generation = f"{r['ms_per_generation']:.2f} ms (CPU {r['cpu_ms_per_generation']:.2f}) per generation"
        if key == "copy_memory_return_model":
            rows.append(
                row(
                    "Copy Memory return model, s per 100k training episodes",
                    key,
                    "s",
                    r["s_per_100k_train_episodes"],
                    per_generation,
                )
            )
            continue
        label = {"true_return": "true-return", "return_model": "return-model", "reward_model": "reward-model"}[
            condition
        ]
        rows.append(
            row(
                f"Pendulum-xy {label} generation vs the step loop",
                key,
                "x",
                step_ms / r["ms_per_generation"],
                f"step loop {step_ms:.0f} ms; pbrl {per_generation}",
            )
        )
    for o in measured.get("logging") or []:
        rows.append(
            row(
                f"logging overhead, {o['task']} return model",
                "logging",
                "%",
                o["overhead_inside_log_pct"],
                f"on/off {o['overhead_pct']:+.1f} % wall",
            )
        )
    for m in measured.get("memory") or []:
        detail = " -> ".join(f"{r['max_rss_mb']:.0f} MB at {r['train_episodes']}" for r in m["runs"])
        rows.append(
            row(
                f"peak RSS growth, {m['task']} return model (% of the smaller budget's)",
                "memory",
                "%",
                100 * m["growth_mb"] / m["runs"][0]["max_rss_mb"],
                detail,
            )
        )
    for task, condition in MODEL_JOBS:
        a = (measured.get("model") or {}).get(f"{task}/{condition}")
        if not a:
            continue
        for name, what in (("train", "training step"), ("predict", "prediction")):
            m, k, n = a[name]["gemm_shape"]
            detail = (
                f"{a[name]['flops'] / 1e9:.3f} GFLOP in {a[name]['ms']:.2f} ms; matmul {m}x{k}x{n} {a[name]['gemm_gflops']:.1f} GFLOP/s "
                f"({a[name]['ms_at_gemm_rate']:.2f} ms), gap {a[name]['gap']:.1f}x; 1024^3 GEMM {a['large_gemm_gflops']:.1f} GFLOP/s"
            )
            rows.append(
                row(
                    f"{task} {condition.replace('_', ' ')} TCN {what}, GFLOP/s",
                    f"model_{name}",
                    "GFLOP/s",
                    a[name]["gflops"],
                    detail,
                )
            )
    return rows


def projected_grid(runs: list[dict], seeds: int = 8, cores: int = 2, episodes: int = PER_100K) -> dict | None:
    """The full grid's wall time from the runs table's seconds per 100k: every task x condition
    present, `seeds` runs each, spread over `cores` with no slowdown from sharing. A projection."""
    if not runs:
        return None
    total = sum(r["s_per_100k_train_episodes"] * episodes / PER_100K for r in runs) * seeds
    return {
        "runs": len(runs) * seeds,
        "seeds": seeds,
        "cores": cores,
        "episodes_per_run": episodes,
        "cpu_s": total,
        "wall_s": total / cores,
        "from": sorted({f"{r['task']}/{r['condition']}" for r in runs}),
    }
