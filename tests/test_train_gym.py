"""End-to-end runs of generic gymnasium tasks (task=gym and the presets), tiny budgets.

The log checks are those of the built-in tasks (tests/test_train.py), with each episode's own
length: every episode logged once, in order, with its real `steps`, arrays of that length, the
true return the sum of its rewards, mean-of-best-8 the mean of the eval returns, preferences
between training episodes, one model round per generation.
"""

from __future__ import annotations

import math
from collections import Counter

import numpy as np
import pytest
from helpers import compose_run, messages

from pbrl.config import ConfigError
from pbrl.loop import run

SMALL = ["task.population=4", "task.children=4", "eval.n_best=2"]  # 8 training + 2 eval episodes per generation


def check_log(path, generations: int, obs_dim: int, act_dim: int, max_steps: int, model: bool) -> list[dict]:
    scan, log = messages(path)
    assert scan.complete
    episodes = log["/episode"]
    assert [e["episode"] for e in episodes] == list(range(generations * 10))
    assert Counter(e["role"] for e in episodes) == {
        "child": 4 * generations,
        "parent": 4 * generations,
        "eval": 2 * generations,
    }
    for e in episodes:
        steps = e["steps"]
        assert 1 <= steps <= max_steps
        assert e["obs_dim"] == obs_dim and e["act_dim"] == act_dim
        assert (
            len(e["observations"]) == steps * obs_dim
            and len(e["actions"]) == steps * act_dim
            and len(e["rewards"]) == steps
        )
        assert math.isclose(sum(e["rewards"]), e["true_return"], rel_tol=1e-6, abs_tol=1e-6)
    gens = log["/generation"]
    assert len(gens) == generations
    for g in gens:
        evals = [e["true_return"] for e in episodes if e["role"] == "eval" and e["generation"] == g["generation"]]
        assert math.isclose(g["mean_best8"], float(np.mean(evals)), rel_tol=1e-12)
    prefs = log.get("/preference", [])
    if model:
        assert len(prefs) >= 2 * generations and len(log["/model"]) == generations
        train_ids = {e["episode"] for e in episodes if e["role"] != "eval"}
        assert all(p["episode_a"] in train_ids and p["episode_b"] in train_ids for p in prefs)
        assert all(math.isfinite(e["predicted_return"]) for e in episodes if e["role"] != "eval")
    else:
        assert not prefs and "/model" not in log
    return episodes


def test_cartpole_positions_discrete_early_termination(tmp_path):
    cfg = compose_run(
        [
            "task=cartpole_positions",
            "condition=return_model",
            *SMALL,
            "task.max_steps=60",
            "budget.episodes=24",
            "seed=2",
        ]
    )
    run(cfg, tmp_path)
    episodes = check_log(tmp_path / "log.mcap", 3, obs_dim=2, act_dim=2, max_steps=60, model=True)
    lengths = [e["steps"] for e in episodes]
    assert min(lengths) < 60  # episodes end early when the pole falls
    for e in episodes:
        onehot = np.array(e["actions"]).reshape(e["steps"], 2)
        assert set(onehot.sum(axis=1)) == {1.0} and set(onehot.ravel()) <= {0.0, 1.0}
        assert e["true_return"] == e["steps"]  # +1 per step
    scan, _ = messages(tmp_path / "log.mcap")
    assert scan.metadata["pbrl"]["task"] == "cartpole_positions"
    assert scan.metadata["pbrl"]["steps_per_episode"] == "60"


def test_mountaincar_position_only(tmp_path):
    cfg = compose_run(
        [
            "task=mountaincar_position",
            "condition=return_model",
            *SMALL,
            "task.max_steps=40",
            "budget.episodes=16",
            "seed=3",
        ]
    )
    run(cfg, tmp_path)
    episodes = check_log(tmp_path / "log.mcap", 2, obs_dim=1, act_dim=1, max_steps=40, model=True)
    assert all(-1.0 <= a <= 1.0 for e in episodes for a in e["actions"])  # clipped to the Box


@pytest.mark.slow
def test_same_seed_same_log(tmp_path):
    overrides = ["task=cartpole_positions", *SMALL, "task.max_steps=40", "budget.episodes=16"]
    for d, seed in (("a", 4), ("b", 4), ("c", 5)):
        run(compose_run([*overrides, f"seed={seed}"]), tmp_path / d)
    a, b, c = (messages(tmp_path / d / "log.mcap")[1] for d in "abc")
    assert a == b
    assert a["/episode"] != c["/episode"]


@pytest.mark.slow
def test_generic_pendulum_v1_logs_what_native_pendulum_xy_logs(tmp_path):
    # gymnasium's Pendulum-v1 seen as [cos, sin] through task=gym, with Pendulum-xy's sizes: the same run.
    generic = ["task=gym", "task.env_id=Pendulum-v1", "task.observe=[0,1]", "task.hidden=[32,64]"]
    common = [*SMALL, "condition=true_return", "budget.episodes=16", "seed=6"]
    run(compose_run(["task=pendulum_xy", *common]), tmp_path / "native")
    run(compose_run([*generic, *common]), tmp_path / "generic")
    native, gym_log = (messages(tmp_path / d / "log.mcap")[1] for d in ("native", "generic"))
    assert native == gym_log


@pytest.mark.parametrize(
    "overrides,key",
    [
        (["task=gym", "task.env_id=NoSuchEnv-v0"], "task.env_id"),
        (["task=cartpole_positions", "task.observe=[0,9]"], "task.observe"),
        (["task=gym"], "task.env_id"),
        (["task=copy_memory", "task.observe=[0]"], "task.observe"),
        (["task=cartpole_positions", "task.vector=threads"], "task.vector"),
        (["task=cartpole_positions", "task.max_steps=0"], "task.max_steps"),
        (["task=cartpole_positions", "task.name=copy_memory"], "task.name"),
    ],
)
def test_bad_input_fails_before_compute(tmp_path, overrides, key):
    with pytest.raises(ConfigError, match=key.replace(".", r"\.")):
        run(compose_run(overrides), tmp_path / "job")
    assert not (tmp_path / "job").exists()


@pytest.mark.slow
def test_interrupted_cartpole_run_resumes_to_the_same_log(tmp_path, monkeypatch):
    # The checkpoint keeps the buffer's episode lengths: a run stopped after generation 2 and run
    # again logs what an uninterrupted run logs.
    import pbrl.loop as train

    overrides = [
        "task=cartpole_positions",
        "condition=return_model",
        *SMALL,
        "task.max_steps=40",
        "budget.episodes=32",
        "checkpoint.every=1",
        "seed=8",
    ]
    run(compose_run(overrides), tmp_path / "whole")
    real = train.generation

    def stop_at_3(parts, state):
        if state.generation == 3:
            raise KeyboardInterrupt
        return real(parts, state)

    monkeypatch.setattr(train, "generation", stop_at_3)
    with pytest.raises(KeyboardInterrupt):
        run(compose_run(overrides), tmp_path / "cut")
    assert (tmp_path / "cut" / "checkpoint.pt").exists()
    monkeypatch.setattr(train, "generation", real)
    summary = run(compose_run(overrides), tmp_path / "cut")
    assert summary.resumed_from == 3
    assert messages(tmp_path / "cut" / "log.mcap")[1] == messages(tmp_path / "whole" / "log.mcap")[1]
