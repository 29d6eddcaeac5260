"""The benchmark's tables as markdown, and the machine they were measured on."""

from __future__ import annotations

import contextlib
import os
import platform
import subprocess
from pathlib import Path

from benchmarks.speed.common import ROOT


def machine() -> dict:
    import numpy
    import torch

    model = ""
    with contextlib.suppress(OSError):
        model = next(
            (line.split(":", 1)[1].strip() for line in open("/proc/cpuinfo") if line.startswith("model name")), ""
        )
    commit = subprocess.run(
        ["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True, text=True
    ).stdout.strip()
    dirty = bool(
        subprocess.run(
            ["git", "status", "--porcelain", "--", "pbrl"], cwd=ROOT, capture_output=True, text=True
        ).stdout.strip()
    )
    return {
        "cpu": model or platform.processor(),
        "cpus_online": os.cpu_count(),
        "pinned_to": sorted(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else None,
        "python": platform.python_version(),
        "numpy": numpy.__version__,
        "torch": torch.__version__,
        "platform": platform.platform(),
        "git": commit + ("+dirty" if dirty else ""),
        "loadavg_start": os.getloadavg(),
    }


def markdown(result: dict) -> str:
    m = result["machine"]
    pinned = m["pinned_to"]
    lines = [
        f"Machine: {m['cpu']}, {m['cpus_online']} CPUs online, run pinned to {len(pinned) if pinned else 'all'} "
        f"({'CPU ' + ','.join(map(str, pinned)) if pinned else ''}); Python {m['python']}, numpy {m['numpy']}, "
        f"torch {m['torch']}; pbrl {m['git']}; load average {m['loadavg_start'][0]:.2f} at start, "
        f"{result['loadavg_end'][0]:.2f} at the end.",
        "",
        *targets_markdown(result),
        "| task | condition | generations measured | generations/s | s per 100k training episodes | CPU s per 100k | MCAP bytes/episode | preferences/generation |",
        "| --- | --- | ---: | ---: | ---: | ---: | ---: | ---: |",
    ]
    for r in result["runs"]:
        lines.append(
            f"| {r['task']} | {r['condition']} | {r['generations']} | {r['generations_per_s']:.1f} | "
            f"{r['s_per_100k_train_episodes']:.1f} | {r['cpu_s_per_100k_train_episodes']:.1f} | {r['log_bytes_per_episode']:.0f} | "
            f"{r['preferences_per_generation']:.1f} |"
        )
    lines += [
        "",
        "Seconds per 100k training episodes are extrapolated linearly from the run of the number of generations "
        "shown (32 training + 8 eval episodes per generation), logging on. Model conditions take "
        f"{_schedule(result['runs'])}.",
        "",
        "| measurement | value |",
        "| --- | --- |",
    ]
    ro = result["rollouts"]
    lines.append(
        f"| one generation's Pendulum-xy rollouts, 32 x 200 steps, memory policy: pbrl | {1e3 * ro['ours_median_s']:.1f} ms (median of {len(ro['ours_s'])}) |"
    )
    lines.append(
        f"| the same with gymnasium.make('Pendulum-v1') + ObservationWrapper, one env.step and one torch MLP forward per step | "
        f"{1e3 * ro['baseline_median_s']:.0f} ms (median of {len(ro['baseline_s'])}) |"
    )
    lines.append(f"| speedup, baseline / pbrl | {ro['speedup']:.0f}x |")
    for o in result["logging"]:
        lines.append(
            f"| logging overhead, {o['task']} return model ({o['generations']} generations, best of {o['pairs']} on/off) | "
            f"{o['overhead_inside_log_pct']:.1f} % (time inside the log's methods / the rest); on/off difference {o['overhead_pct']:+.1f} % wall |"
        )
    for mem in result["memory"]:
        runs = mem["runs"]
        desc = ", ".join(
            f"{r['max_rss_mb']:.0f} MB at {r['train_episodes']} episodes ({r['preferences']} preferences; {r['rss_end_mb']:.0f} MB at the end)"
            for r in runs
        )
        lines.append(
            f"| peak RSS (ru_maxrss), {mem['task']} {mem['condition']}, fresh process | {desc}: {mem['growth_mb']:+.1f} MB |"
        )
    lines += scaling_markdown(result.get("scaling"))
    grid = result.get("projection")
    if grid:
        lines += [
            "",
            f"PROJECTION, not a measurement: the full grid ({grid['runs']} runs = {len(grid['from'])} task x condition x "
            f"{grid['seeds']} seeds, {grid['episodes_per_run']} training episodes each) from the runs table's seconds per 100k: "
            f"{grid['cpu_s'] / 60:.1f} core-minutes, {grid['wall_s'] / 60:.1f} minutes on {grid['cores']} cores if two runs at once "
            "cost what one costs alone (the grid's wall time is measured separately).",
        ]
    return "\n".join(lines) + "\n"


def _fmt(x, unit: str) -> str:
    if x is None:
        return "–"
    return f"{x:.1f}x" if unit == "x" else f"{x:.1f} {unit}" if unit in ("s", "%") else f"{x:.2f}"


def targets_markdown(result: dict) -> list[str]:
    rows = result.get("targets")
    if not rows:
        return []
    lines = [
        "Targets (issue 14), measured in this call:",
        "",
        "| target | measured | goal | met | detail |",
        "| --- | ---: | --- | --- | --- |",
    ]
    for r in rows:
        met = "–" if r["met"] is None else "yes" if r["met"] else "**no**"
        lines.append(
            f"| {r['target']} | {_fmt(r['value'], r['unit'])} | {r['goal'] or 'report'} | {met} | {r['detail']} |"
        )
    t = result.get("targets_setup", {})
    gens = ", ".join(f"{task} {g}" for task, g in t.get("generations", {}).items())
    lines += [
        "",
        f"Generation timings: the fastest of {t.get('rounds', '?')} round(s), runs of {gens} generations "
        "(32 training + 8 eval episodes each, logging on); the step loop is one Pendulum-v1 gymnasium generation of 32 episodes "
        f"(one env.step and one torch MLP forward per step), the fastest of {t.get('step_loop_per_round', 1)} per round. Logging: time inside RunLog's methods over the "
        "rest of the return-model run. Memory: peak RSS growth between the two budgets. GFLOP/s: the net's useful FLOPs (forward + backward, `tcn_flops`) "
        "over wall time, against torch.matmul on GEMMs of the same FLOPs in the convolutions' im2col shape (M = episodes x T, "
        "K = channels x kernel, N = channels) on this core.",
        "",
    ]
    return lines


def scaling_markdown(scale: dict | None) -> list[str]:
    if not scale:
        return []
    lines = [
        "",
        f"How cost grows ({scale['task']}, this checkout): marginal ms per generation (a (1 + {scale['generations']})-generation run minus a "
        "1-generation run, over "
        + str(scale["generations"])
        + "), P parents + P children training episodes and 8 eval episodes per "
        "generation, every episode T steps. Episode length is patched in the benchmark only (pbrl's Pendulum-xy has 200 steps).",
        "",
        "| condition | parents P | children | steps T | training episode-steps per generation | ms per generation | CPU ms per generation | µs per training episode-step | fixed ms per run | preferences per generation |",
        "| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |",
    ]
    for r in scale["rows"]:
        lines.append(
            f"| {r['condition']} | {r['population']} | {r['children']} | {r['steps']} | {2 * r['population'] * r['steps']} | "
            f"{r['ms_per_generation']:.1f} | {r['cpu_ms_per_generation']:.1f} | {r['us_per_train_episode_step']:.3f} | {r['fixed_ms']:.0f} | {r['preferences_per_generation']:.1f} |"
        )
    lines += [
        "",
        "ms per generation ≈ µs per training episode-step x 2P x T / 1000 (the eval episodes and the model's training are inside it; "
        "the training grows with T and the preferences asked, not with P).",
    ]
    return lines


def _schedule(runs: list[dict]) -> str:
    t = runs[0]["train"]
    per_pref = t.get("steps_per_preference", 0)
    steps = f"{t['steps_per_generation']} + {per_pref} per preference" if per_pref else f"{t['steps_per_generation']}"
    return f"{steps} Adam steps per generation on minibatches of {t['batch_size']} pairs"


def jsonable(x):
    """json.dumps's `default`: arrays as lists, paths as strings."""
    if hasattr(x, "tolist"):
        return x.tolist()
    if isinstance(x, Path):
        return str(x)
    return float(x) if isinstance(x, (int, float)) else str(x)
