"""Bounds on the work and memory of one generation, and config strings that become paths: both are
checked before any compute, with the key and the allowed range in the message (pbrl.config)."""

from __future__ import annotations

import dataclasses
import subprocess
import sys
from pathlib import Path

import pytest
from helpers import compose_run

from pbrl import config as C
from pbrl.config import ConfigError, RunConfig, validate

ROOT = Path(__file__).resolve().parents[1]

# Numeric keys that do not set how much a generation computes or holds, and why.
NOT_WORK = {
    "seed": "names random streams",
    "task.sigma": "a mutation scale",
    "task.return_scale": "a scale for the teacher",
    "task.skip_below": "a return threshold",
    "condition.history": "checked as task.history is (the condition's override of it)",
    "model.dropout": "a probability",
    "train.lr": "a step size",
    "train.label_noise": "a probability",
    "teacher.gamma": "a discount",
    "teacher.skip_below": "a return threshold",
    "teacher.beta": "a temperature",
    "teacher.return_scale": "a scale",
    "teacher.eps_mistake": "a probability",
    "teacher.eps_equal": "a fraction",
    "teacher.port": "a port",
    "teacher.timeout_s": "how long a person may take (a wait, checked by the stop request)",
    "task.observe": "indices into the env's observation, checked against it",
    "checkpoint.every": "how often state is saved: the same work in any generation",
}


def _numeric_keys(node=RunConfig(), prefix: str = "") -> list[str]:
    out = []
    for f in dataclasses.fields(node):
        value, key = getattr(node, f.name), f"{prefix}{f.name}"
        if dataclasses.is_dataclass(value):
            out += _numeric_keys(value, f"{key}.")
        elif f.type in ("int", "float", "Optional[int]", "Optional[float]", "list[int]", "Optional[list[int]]"):
            out.append(key)
    return out


def test_every_numeric_key_is_bounded_or_listed_as_no_work():
    keys = set(_numeric_keys())
    assert keys, "no numeric keys found: the schema's annotations changed"
    unbounded = keys - set(C.BOUNDS) - set(NOT_WORK)
    assert not unbounded, (
        f"keys that may set a generation's work with no bound in pbrl.config.BOUNDS: {sorted(unbounded)}"
    )
    assert set(C.BOUNDS) <= keys and not set(C.BOUNDS) & set(NOT_WORK)


def _with(cfg: RunConfig, key: str, value) -> RunConfig:
    *path, last = key.split(".")
    node = cfg
    for part in path:
        node = getattr(node, part)
    setattr(node, last, [value] if isinstance(getattr(node, last), list) else value)
    return cfg


def _at_bound(key: str):
    """The bound's largest value, typed as the key is."""
    hi = C.BOUNDS[key][1]
    default = C._get(RunConfig(), key)
    sample = default[0] if isinstance(default, list) else default
    return float(hi) if isinstance(sample, float) else int(hi)


@pytest.mark.parametrize("key", sorted(C.BOUNDS))
def test_each_bound_names_the_key_and_its_range(key):
    lo, hi = C.BOUNDS[key]
    at = _at_bound(key)
    with pytest.raises(ConfigError) as err:
        validate(_with(compose_run([]), key, at * 10 if isinstance(at, float) else at + 1))
    message = str(err.value)
    assert message.startswith(f"invalid config: {key}=") and f"[{lo:g}, {hi:g}]" in message, message
    try:  # at its bound the key passes its own check (a derived limit may still refuse the combination)
        C._validate_bounds(_with(compose_run([]), key, at))
    except ConfigError as err:
        assert not str(err).startswith(f"invalid config: {key}="), err


@pytest.mark.parametrize(
    "overrides,keys,allowed",
    [
        # the endless generation: 1e-300 episodes per preference would ask ~3e301 preferences in generation 0
        (
            ["schedule=fixed_rate", "schedule.episodes_per_preference=1e-300"],
            "schedule.episodes_per_preference",
            "[0.0032, 1e+09]: at most 10000 preferences per generation of 32",
        ),
        (["train.batch_size=100000000"], "train.batch_size", "[1, 65536]"),
        # rl-teacher's annealer after the first 32 of 640 episodes: 32 + (1e6 - 32) (1 - 0.01^(32/640)) = 205697.2
        (
            ["schedule=anneal", "schedule.total=1000000", "budget.episodes=640"],
            "schedule.total, schedule.pretrain",
            "anneal's first generation would ask 205697",
        ),
        # up to 200 preferences x 1000 steps each = 200000 steps in one round
        (
            ["train.steps_per_preference=1000", "schedule.max_per_generation=200"],
            "train.steps_per_generation, train.steps_per_preference",
            "at most 100000 training steps",
        ),
        (
            ["task.population=2000", "model.ensemble=2", "query=entropy"],
            "query.candidates",
            "null scores all 2031120 pairs",
        ),
        (
            ["task=pendulum_xy", "train.batch_size=65536"],
            "train.batch_size, model.ensemble, task.return_model",
            "floats of activations",
        ),
        (
            ["task=pendulum_xy", "condition=reward_model", "model.ensemble=64", "train.batch_size=1024"],
            "train.batch_size, model.ensemble, task.reward_model",
            "floats of activations",
        ),
        # Copy Memory's MLP 1024 x 1 -> 4096 -> 4096 -> 4096 -> 1 has 37765121 parameters; x (4096 + 16 + 8) episodes x 7 steps > 2^34
        (
            ["task.hidden=[4096,4096,4096]", "task.history=1024", "task.population=4096"],
            "task.history, task.hidden, task.population, task.children, eval.n_best",
            "policy multiply-adds",
        ),
    ],
)
def test_derived_limits_name_the_keys(overrides, keys, allowed):
    with pytest.raises(ConfigError) as err:
        validate(compose_run(overrides))
    message = str(err.value)
    assert message.startswith(f"invalid config: {keys}=") and allowed in message, message


def test_paper_settings_and_the_experiments_are_well_inside_the_bounds():
    for overrides in (
        [],
        ["task=pendulum_xy", "condition=reward_model"],
        ["task=pendulum_xy", "model.ensemble=5"],
        ["task=pendulum_xy", "model.ensemble=3", "query=entropy", "schedule=fixed_rate"],
        ["task=pendulum_xy", "schedule=anneal"],
        ["task=lunarlander_no_velocity"],
    ):
        validate(compose_run(overrides))


def test_a_gym_tasks_episode_length_is_checked_once_the_env_is_known():
    """task.max_steps (or the env's own limit) sets the episode length: validate_size, called by
    pbrl.loop.run after the env is inspected, bounds what it makes of a generation."""
    cfg = compose_run(
        ["task=cartpole_positions", "task.max_steps=100000", "task.population=1024", "task.children=1024"]
    )
    validate(cfg)  # each key alone is within its range ...
    with pytest.raises(
        ConfigError,
        match=r"task.population, task.children, eval.n_best, task.max_steps=.*at most 16777216 episode steps",
    ):
        C.validate_size(cfg, 100_000, 2, 2)  # ... but not 2056 episodes of 100k steps


@pytest.mark.parametrize("key", C.PATH_KEYS)
@pytest.mark.parametrize("value", ["../../esc", "a/b", "a\\b", "..", ".", "", "x\0y"])
def test_config_strings_that_become_paths_cannot_leave_the_folder(key, value):
    with pytest.raises(ConfigError) as err:
        validate(_with(compose_run([]), key, value))
    assert str(err.value).startswith(f"invalid config: {key}=") and "path separator" in str(err.value)


@pytest.mark.slow
@pytest.mark.parametrize("mode", ["run", "multirun"])
def test_a_name_with_dots_creates_no_folder_outside_runs(tmp_path, mode):
    """Hydra makes the run folder from task.name before the run starts: the resolver in conf/ refuses
    it first, with one line naming the key, in a single run and in a multirun."""
    cwd = tmp_path / "a" / "b"
    cwd.mkdir(parents=True)
    args = ["-m", "hydra.sweep.dir=multirun/x"] if mode == "multirun" else []
    out = subprocess.run(
        [
            sys.executable,
            "-m",
            "pipelines.train",
            *args,
            "task.name=../../esc",
            "budget.episodes=32",
            "log.progress=false",
        ],
        cwd=cwd,
        capture_output=True,
        text=True,
        timeout=300,
        env={**__import__("os").environ, "PYTHONPATH": str(ROOT)},
    )
    lines = [line for line in out.stderr.splitlines() if line.strip()]
    assert (
        out.returncode == 2
        and lines == [lines[-1]]
        and lines[0].startswith("error: invalid config: task.name='../../esc'")
    ), out.stdout + out.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a"]  # nothing escaped
    assert not list(cwd.rglob("esc"))
