"""The imitation peer (benchmarks/peers/): its tasks are pbrl's bit for bit, and a tiny run writes what it should.

Needs the peer venv (`python benchmarks/peers/make_env.py`, imitation 1.0.1 on gymnasium 0.29); skipped without
it (all but the campaign plan, which needs none). Each side runs under its own interpreter: pbrl's envs under this one (pbrl's venv), the peer's
(benchmarks/peers/peer_envs.py) under benchmarks/peers/.venv/bin/python, on the same reset seeds and actions.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
PEERS = ROOT / "benchmarks" / "peers"
PEER_PYTHON = PEERS / ".venv" / "bin" / "python"

pytestmark = pytest.mark.slow
needs_peer_venv = pytest.mark.skipif(
    not PEER_PYTHON.exists(),
    reason="benchmarks/peers/.venv does not exist (make it with `python benchmarks/peers/make_env.py`)",
)

STEPS = {"copy_memory": 7, "pendulum_xy": 200}
FIELDS = ("obs", "rewards", "terminated", "truncated")


def _inputs(task: str, dtype, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """16 reset seeds as pbrl draws them ([0, 2^31)) and action sequences (16, T, 1): Copy Memory's
    unbounded (outside [0, 1] too), Pendulum's torques in [-5, 5] with the bounds ±2 and beyond."""
    k, t = 16, STEPS[task]
    seeds = rng.integers(0, 2**31, size=k, dtype=np.int64)
    seeds[:3] = [0, 1, 12345]
    if task == "copy_memory":
        actions = rng.normal(0.5, 1.0, size=(k, t, 1))
        actions[0, :, 0] = [0.0, 1.0, -1.0, 0.5, 2.0, 0.25, 0.75]
    else:
        actions = rng.uniform(-5, 5, size=(k, t, 1))
        actions[0, :4, 0] = [5.0, -5.0, 2.0, -2.0]
    return seeds, actions.astype(dtype)


def _play(python: str, side: str, task: str, inputs: Path, out: Path) -> dict[str, np.ndarray]:
    cmd = [python, str(PEERS / "equivalence.py"), "--side", side, "--task", task, "--inputs", str(inputs)]
    subprocess.run([*cmd, "--out", str(out)], check=True, cwd=ROOT, timeout=300)
    with np.load(out) as f:
        return {k: f[k] for k in f.files}


@needs_peer_venv
@pytest.mark.parametrize("task", ["copy_memory", "pendulum_xy"])
@pytest.mark.parametrize("dtype", [np.float32, np.float64], ids=["float32", "float64"])
def test_peer_envs_match_pbrl_bit_for_bit(task, dtype, tmp_path):
    seeds, actions = _inputs(task, dtype, np.random.default_rng(7))
    np.savez(tmp_path / "in.npz", seeds=seeds, actions=actions)
    ours = _play(sys.executable, "pbrl", task, tmp_path / "in.npz", tmp_path / "pbrl.npz")
    peer = _play(str(PEER_PYTHON), "peer", task, tmp_path / "in.npz", tmp_path / "peer.npz")
    assert str(ours["gymnasium_version"]).startswith("1.") and str(peer["gymnasium_version"]) == "0.29.1"
    t = STEPS[task]
    for k in FIELDS:
        assert peer[k].shape == ours[k].shape and peer[k].dtype == ours[k].dtype, k
        assert np.array_equal(peer[k], ours[k]), f"{task} {k}: peer env differs from pbrl's single env"
        assert np.array_equal(ours[f"vec_{k}"], ours[k]), f"{task} {k}: pbrl's vector env differs from its single env"
    assert peer["obs"].dtype == np.float32 and peer["obs"].shape[1] == t + 1
    ends = peer["terminated"] | peer["truncated"]
    assert ends[:, -1].all() and not ends[:, :-1].any()  # every episode ends after exactly T steps
    # Copy Memory terminates, Pendulum-xy is truncated by its TimeLimit(200), on both sides
    assert (peer["terminated"][:, -1].all(), peer["truncated"][:, -1].all()) == (
        (True, False) if task == "copy_memory" else (False, True)
    )


@needs_peer_venv
def test_oracle_teacher_is_the_synthetic_gatherer_at_temperature_0():
    out = subprocess.run(
        [str(PEER_PYTHON), str(PEERS / "peer_teacher.py")], check=True, capture_output=True, text=True, timeout=120
    )
    check = json.loads(out.stdout)
    assert check["agree_where_returns_clearly_differ"] and check["clearly_different_pairs"] > 1000
    assert check["ties_ours"] == 400  # exact ties, and the same rewards reordered (equal in float64)


POINT_FIELDS = {
    "point",
    "trigger",
    "wall_s",
    "elapsed_s",
    "cpu_s",
    "env_steps",
    "agent_steps",
    "episodes",
    "preferences",
    "iteration",
    "reward_accuracy",
    "eval_episodes",
    "eval_return_mean",
    "eval_return_std",
    "eval_return_min",
    "eval_return_max",
    "eval_s",
}
SUMMARY_FIELDS = {
    "config",
    "versions",
    "machine",
    "cap_reached",
    "finished",
    "train_wall_s",
    "train_cpu_s",
    "eval_wall_s",
    "wall_s",
    "setup_s",
    "env_steps",
    "agent_steps",
    "episodes",
    "env_steps_per_s",
    "env_steps_per_cpu_s",
    "preferences",
    "ties",
    "query_schedule",
    "iterations_done",
    "reward_train_s",
    "reward_train_cpu_s",
    "reward_minibatches",
    "reward_accuracy",
    "reward_loss",
    "points",
    "final_eval_return_mean",
    "final_eval_return_std",
}
RUNS = {
    # task, algorithm, reward, fragment, comparisons, wall cap, agent settings: a few seconds each
    "copy_memory-ppo-preferences": (
        ["--task", "copy_memory", "--algo", "ppo", "--reward", "preferences", "--fragment", "whole"]
        + ["--comparisons", "40", "--wall-cap", "120", "--total-timesteps", "1500", "--num-iterations", "3"]
        + ["--n-envs", "4", "--rl-kwargs", '{"n_steps": 64}', "--eval-every-steps", "500"]
    ),
    "pendulum_xy-recurrent_ppo-preferences-default_fragment": (
        ["--task", "pendulum_xy", "--algo", "recurrent_ppo", "--reward", "preferences", "--fragment", "default"]
        + ["--comparisons", "10", "--wall-cap", "120", "--total-timesteps", "400", "--num-iterations", "2"]
        + ["--n-envs", "2", "--rl-kwargs", '{"n_steps": 100, "batch_size": 50, "n_epochs": 2}']
        + ["--eval-every-steps", "1000", "--eval-every-s", "60"]
    ),
    "pendulum_xy-ppo-true_reward-capped": (
        ["--task", "pendulum_xy", "--algo", "ppo", "--reward", "true_reward", "--wall-cap", "2"]
        + ["--n-envs", "2", "--rl-kwargs", '{"n_steps": 128}']
    ),
}


@needs_peer_venv
@pytest.mark.parametrize("name", list(RUNS))
def test_short_peer_run_writes_points_and_summary(name, tmp_path):
    args = RUNS[name]
    out = tmp_path / "run"
    cmd = [str(PEER_PYTHON), str(PEERS / "run_peer.py"), "--seed", "0", "--eval-episodes", "4", "--out", str(out)]
    subprocess.run(cmd + args, check=True, cwd=ROOT, timeout=600)
    points = [json.loads(line) for line in (out / "points.jsonl").read_text().splitlines()]
    summary = json.loads((out / "summary.json").read_text())
    assert len(points) >= 2 and len(points) == summary["points"]
    for p in points:
        assert set(p) == POINT_FIELDS, set(p) ^ POINT_FIELDS
        assert p["eval_episodes"] == 4 and np.isfinite(p["eval_return_mean"])
    assert points[0]["trigger"] == ["start"] and points[-1]["trigger"] == ["final"]
    assert [p["point"] for p in points] == list(range(len(points)))
    for key in ("preferences", "env_steps", "episodes", "wall_s", "agent_steps"):
        values = [p[key] for p in points]
        assert values == sorted(values), f"{key} not monotone: {values}"
    assert set(summary) == SUMMARY_FIELDS, set(summary) ^ SUMMARY_FIELDS
    assert summary["preferences"] == points[-1]["preferences"]
    assert summary["env_steps"] == points[-1]["env_steps"] > 0
    assert {"platform", "cpu_count"} <= set(summary["machine"])
    assert summary["versions"]["imitation"] == "1.0.1" and summary["versions"]["gymnasium"] == "0.29.1"
    config = summary["config"]
    if config["reward"] == "preferences":
        assert summary["finished"] and summary["preferences"] == config["comparisons"] == sum(summary["query_schedule"])
        assert config["reward_net"]["inputs"] == ["obs", "act", "next_obs"]
        assert config["fragment_steps"] == (STEPS[config["task"]] if config["fragment"] == "whole" else 100)
        assert summary["iterations_done"] == config["num_iterations"] + 1  # imitation's rounds: initial + iterations
    else:
        assert summary["cap_reached"] and summary["preferences"] == 0
        assert config["wall_cap"] <= summary["train_wall_s"] < config["wall_cap"] + 5.0


def test_campaign_plan_is_the_readme_grid():
    out = subprocess.run(
        [sys.executable, str(PEERS / "campaign.py"), "--dry-run", "--out", "/nonexistent/peers"],
        check=True,
        capture_output=True,
        text=True,
        timeout=60,
    )
    lines = [line.split() for line in out.stdout.splitlines()]
    assert len(lines) == 32  # Pendulum-xy: 2 algos x 2 fragments x 4 seeds + 4 references; Copy Memory: 8 + 4

    def arg(line, flag):
        return line[line.index(flag) + 1] if flag in line else None

    pref = [line for line in lines if arg(line, "--reward") == "preferences"]
    assert len(pref) == 24 and all(int(arg(line, "--seed")) in range(4) for line in pref)
    assert {int(arg(line, "--seed")) for line in lines if arg(line, "--reward") == "true_reward"} == {0, 1}
    assert {arg(line, "--fragment") for line in pref if arg(line, "--task") == "copy_memory"} == {"whole"}
    assert {(arg(line, "--task"), arg(line, "--wall-cap")) for line in lines} == {
        ("copy_memory", "250"),
        ("pendulum_xy", "950"),
    }
    budgets = {(arg(line, "--task"), int(arg(line, "--seed"))): int(arg(line, "--comparisons")) for line in pref}
    assert all(7000 <= b <= 8000 for (task, _), b in budgets.items() if task == "copy_memory"), budgets
    assert all(6500 <= b <= 7000 for (task, _), b in budgets.items() if task == "pendulum_xy"), budgets
