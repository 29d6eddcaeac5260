"""End-to-end runs composed from the real Hydra configs, with tiny budgets."""

from __future__ import annotations

import json
import math
from collections import Counter

import numpy as np
import pytest
from helpers import compose_run, messages

from pbrl.config import ConfigError
from pbrl.job.directory import AlreadyComplete
from pbrl.log.reader import is_complete
from pbrl.loop import run

TASKS = ["copy_memory", "pendulum_xy"]
CONDITIONS = ["return_model", "reward_model", "true_return", "no_memory"]


@pytest.mark.slow
@pytest.mark.parametrize("task", TASKS)
@pytest.mark.parametrize("condition", CONDITIONS)
def test_run_logs_every_episode_and_preference(tmp_path, task, condition):
    generations = 3
    cfg = compose_run([f"task={task}", f"condition={condition}", f"budget.episodes={32 * generations + 5}", "seed=1"])
    summary = run(cfg, tmp_path)
    assert summary.generations == generations and summary.episodes == 32 * generations
    scan, log = messages(tmp_path / "log.mcap")
    assert scan.complete
    episodes = log["/episode"]
    assert len(episodes) == generations * (32 + 8) == summary.episodes + summary.eval_episodes
    assert [e["episode"] for e in episodes] == list(range(len(episodes)))
    roles = Counter(e["role"] for e in episodes)
    assert roles == {"child": 16 * generations, "parent": 16 * generations, "eval": 8 * generations}
    steps = 7 if task == "copy_memory" else 200
    obs_dim = 1 if task == "copy_memory" else 2
    for e in episodes[:40]:
        assert e["steps"] == steps and len(e["observations"]) == steps * obs_dim and len(e["rewards"]) == steps
        assert math.isclose(sum(e["rewards"]), e["true_return"], rel_tol=1e-6, abs_tol=1e-6)
    meta = scan.metadata["pbrl"]
    assert meta["task"] == task and meta["condition"] == condition
    assert json.loads(meta["config"])["seed"] == 1
    gens = log["/generation"]
    assert len(gens) == generations
    by_gen = {}
    for e in episodes:
        if e["role"] == "eval":
            by_gen.setdefault(e["generation"], []).append(e["true_return"])
    for g in gens:
        assert math.isclose(g["mean_best8"], float(np.mean(by_gen[g["generation"]])), rel_tol=1e-12)
    prefs = log.get("/preference", [])
    assert len(prefs) == summary.preferences
    if condition in ("return_model", "reward_model"):
        assert summary.preferences >= 2 * generations  # patience 2: at least two per generation
        assert len(log["/model"]) == generations
        assert (
            meta["model_params"]
            == {
                ("copy_memory", "return_model"): "441",
                ("copy_memory", "reward_model"): "441",
                ("pendulum_xy", "return_model"): "5497",
                ("pendulum_xy", "reward_model"): "5761",
            }[task, condition]
        )
        train_ids = {e["episode"] for e in episodes if e["role"] != "eval"}
        assert all(p["episode_a"] in train_ids and p["episode_b"] in train_ids for p in prefs)
    else:
        assert summary.preferences == 0 and "/model" not in log
    assert meta["history"] == ("1" if condition == "no_memory" else str(cfg.task.history))


def _contents(path):
    _, log = messages(path)
    return log


@pytest.mark.parametrize("task", TASKS)
@pytest.mark.slow
def test_same_seed_same_log(tmp_path, task):
    cfg = compose_run([f"task={task}", "budget.episodes=96", "seed=4"])
    run(cfg, tmp_path / "a")
    run(cfg, tmp_path / "b")
    run(compose_run([f"task={task}", "budget.episodes=96", "seed=5"]), tmp_path / "c")
    a, b, c = (_contents(tmp_path / d / "log.mcap") for d in "abc")
    assert a == b
    assert a["/episode"] != c["/episode"]


def test_complete_log_is_never_overwritten(tmp_path):
    cfg = compose_run(["budget.episodes=32"])
    run(cfg, tmp_path)
    before = (tmp_path / "log.mcap").read_bytes()
    with pytest.raises(AlreadyComplete, match="log.mcap"):
        run(cfg, tmp_path)
    assert (tmp_path / "log.mcap").read_bytes() == before


def test_incomplete_log_is_moved_aside_not_overwritten(tmp_path):
    (tmp_path / "log.mcap").write_bytes(b"precious")
    run(compose_run(["budget.episodes=32"]), tmp_path)
    assert (tmp_path / "log.incomplete-1.mcap").read_bytes() == b"precious"
    assert is_complete(tmp_path / "log.mcap")


@pytest.mark.parametrize(
    "override,key",
    [
        ("task.sigma=0", "task.sigma"),
        ("task.sigma=-0.1", "task.sigma"),
        ("task.history=0", "task.history"),
        ("condition.history=0", "condition.history"),
        ("budget.episodes=0", "budget.episodes"),
        ("budget.episodes=-5", "budget.episodes"),
        ("budget.episodes=31", "budget.episodes"),
        ("task.return_model.kernel_size=0", "task.return_model.kernel_size"),
        ("task.reward_model.kernel_size=0", "task.reward_model.kernel_size"),
        ("task.name=cartpole", "task.name"),
        ("condition.name=bogus", "condition.name"),
    ],
)
def test_bad_config_fails_before_compute_naming_the_key(tmp_path, override, key):
    with pytest.raises(ConfigError, match=key.replace(".", r"\.")):
        run(compose_run([override]), tmp_path / "job")
    assert not (tmp_path / "job").exists()  # nothing was created, nothing computed


@pytest.mark.slow
def test_learning_copy_memory_true_return(tmp_path):
    # 150 generations on the true return: mean-of-best-8 must clearly rise over several seeds.
    gains = []
    for seed in range(3):
        cfg = compose_run(["condition=true_return", "budget.episodes=4800", f"seed={seed}"])
        run(cfg, tmp_path / str(seed))
        gens = _contents(tmp_path / str(seed) / "log.mcap")["/generation"]
        first = np.mean([g["mean_best8"] for g in gens[:5]])
        last = np.mean([g["mean_best8"] for g in gens[-5:]])
        gains.append(last - first)
    assert all(g > 0.3 for g in gains), gains
