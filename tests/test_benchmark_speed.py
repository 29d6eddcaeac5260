"""benchmarks.speed at tiny sizes: the targets table, the episode-length patch, the FLOP count, the
scaling rows. Structure and consistency only, never wall times."""

from __future__ import annotations

import math

from helpers import messages

import pbrl.loop
import pbrl.supervisor
import pbrl.tasks.registry
from benchmarks import speed


def _run(ms: float, s100k: float = 0.0) -> dict:
    return {
        "ms_per_generation": ms,
        "cpu_ms_per_generation": ms,
        "s_per_100k_train_episodes": s100k,
        "wall_s": ms / 1e3,
    }


def test_target_rows_against_hand_computed_ratios():
    measured = {
        "step_loop_ms": 400.0,
        "runs": {
            "true_return_generation": _run(4.0),  # 100x: met, at the goal
            "return_model_generation": _run(40.0),  # 10x: not met
            "copy_memory_return_model": _run(9.0, 19.5),
        },
        "logging": [{"task": "pendulum_xy", "overhead_inside_log_pct": 5.5, "overhead_pct": 2.0}],
        "memory": [{"task": "pendulum_xy", "growth_mb": 10.0, "runs": [{"max_rss_mb": 400.0, "train_episodes": 1}]}],
        "model": {},
    }
    rows = {r["key"]: r for r in speed.target_rows(measured)}
    assert set(rows) == {
        "true_return_generation",
        "return_model_generation",
        "copy_memory_return_model",
        "logging",
        "memory",
    }
    t = rows["true_return_generation"]
    assert (t["value"], t["met"], t["goal"]) == (100.0, True, ">= 100")
    r = rows["return_model_generation"]
    assert (r["value"], r["met"]) == (10.0, False)
    c = rows["copy_memory_return_model"]
    assert (c["value"], c["met"], c["unit"]) == (19.5, True, "s")
    lg = rows["logging"]
    assert (lg["value"], lg["met"]) == (5.5, False)
    m = rows["memory"]
    assert (m["value"], m["met"]) == (2.5, True)  # 10 MB of 400 MB
    table = speed.targets_markdown({"targets": list(rows.values()), "targets_setup": {"rounds": 1}})
    assert table[2] == "| target | measured | goal | met | detail |"
    assert sum(line.startswith("| ") for line in table) == 2 + len(rows)
    assert "| Pendulum-xy return-model generation vs the step loop | 10.0x | >= 14 | **no** |" in "\n".join(table)


def test_projected_grid_by_hand():
    runs = [
        {"task": "a", "condition": "x", "s_per_100k_train_episodes": 30.0},
        {"task": "b", "condition": "x", "s_per_100k_train_episodes": 90.0},
    ]
    p = speed.projected_grid(runs)
    assert (p["runs"], p["cpu_s"], p["wall_s"]) == (16, 120.0 * 8, 120.0 * 8 / 2)


def test_episode_length_patch_gives_episodes_of_that_length(tmp_path):
    steps, population = 12, 8
    original_steps = pbrl.tasks.registry.BUILTIN["pendulum_xy"].steps
    cfg = speed.compose(
        "pendulum_xy",
        "return_model",
        2 * 2 * population,
        extra=(f"task.population={population}", f"task.children={population}"),
    )
    make_vec = pbrl.supervisor.make_vec
    with speed.episode_length("pendulum_xy", steps):
        summary = pbrl.loop.run(cfg, tmp_path / "job")
    assert pbrl.tasks.registry.BUILTIN["pendulum_xy"].steps == original_steps and pbrl.supervisor.make_vec is make_vec
    _, topics = messages(summary.log_path)
    episodes = topics["/episode"]
    assert len(episodes) == 2 * (2 * population + 8)
    assert {e["steps"] for e in episodes} == {steps}
    assert {len(e["rewards"]) for e in episodes} == {steps}


def test_model_throughput_counts_the_tcn_flops_by_hand():
    out = speed.model_throughput("pendulum_xy", "return_model", calls=1, repeats=1, predict_episodes=4)
    tcn, steps = out["tcn"], out["steps"]
    assert steps == 200 + 1  # Pendulum-xy's 200 steps, read as T + 1 model steps (model.input=paper)
    c_in, c, k = tcn["in_channels"], tcn["channels"], tcn["kernel_size"]
    first = 2 * c_in * k * c + (2 * c_in * c if c_in != c else 0)  # level 0's first conv and its 1x1 downsample
    per_step = first + 2 * c * k * c + (tcn["levels"] - 1) * 2 * (2 * c * k * c) + 2 * c  # + the other convs + the head
    assert out["predict"]["flops"] == 4 * steps * per_step
    # training: forward, then the weight gradients (as much again) and the input gradients of every
    # layer but those reading the input itself
    assert out["train"]["flops"] == out["train"]["episodes"] * steps * (3 * per_step - first)
    assert out["train"]["episodes"] == 32
    assert out["predict"]["flops"] == _plain_tcn_flops(tcn, 4, steps)  # the straightforward net, counted by torch
    for name in ("train", "predict"):
        r = out[name]
        assert math.isclose(r["gflops"], r["flops"] / (r["ms"] / 1e3) / 1e9)
        assert math.isclose(r["gap"], r["gemm_gflops"] / r["gflops"])
        assert r["gemm_shape"] == [r["episodes"] * steps, c * k, c]


def test_scaling_rows_are_consistent():
    scale = speed.scaling(points=((8, 10),), conditions=("true_return",), generations=1)
    (row,) = scale["rows"]
    assert (
        row["population"],
        row["children"],
        row["steps"],
        row["train_episodes_per_generation"],
        row["eval_episodes_per_generation"],
    ) == (8, 8, 10, 16, 8)
    assert math.isclose(row["us_per_train_episode_step"], 1e3 * row["ms_per_generation"] / (16 * 10))
    lines = speed.scaling_markdown(scale)
    assert any(line.startswith("| true_return | 8 | 8 | 10 | 160 |") for line in lines)


def _plain_tcn_flops(tcn: dict, episodes: int, steps: int) -> int:
    """FlopCounterMode's count of the reference TCN (pbrl/models/tcn_reference.py: conv1d with left
    padding, 1x1 downsample, the head at every step) on episodes x steps: what the hand count above
    must equal."""
    import torch
    from torch.utils.flop_counter import FlopCounterMode

    from pbrl.models import tcn_reference
    from pbrl.models.tcn import TCN, TCNSpec

    params = TCN(TCNSpec(tcn["in_channels"], tcn["channels"], tcn["levels"], tcn["kernel_size"])).state_dict()
    x = torch.zeros(1, episodes, steps, tcn["in_channels"])
    with torch.no_grad(), FlopCounterMode(display=False) as counter:
        tcn_reference.forward(params, x)
    return counter.get_total_flops()
