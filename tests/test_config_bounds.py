"""Bounds on the work and memory of one generation, and config strings that become paths: both are
checked before any compute, with the key and the allowed range in the message (pbrl.config)."""

from __future__ import annotations

import subprocess
import sys
import typing
from pathlib import Path

import numpy as np
import pytest
from helpers import compose_run

from pbrl import config as C
from pbrl.config import ConfigError, RunConfig, validate

ROOT = Path(__file__).resolve().parents[1]

# Numeric keys with no upper bound, and why none is needed: they do not set how much a generation computes or holds.
NOT_WORK = {
    "task.observe": "indices into the env's observation, checked against it",
    "checkpoint.every": "how often state is saved: the same work in any generation",
}  # every float key is bounded (test_every_float_key_fits_a_float32)
KEYS = {k.name: k for k in C.run_keys()}
BOUNDED = sorted(name for name, k in KEYS.items() if k.spec.bounded)


def _is_numeric(hint) -> bool:
    args = [a for a in typing.get_args(hint) if a is not type(None)] or [hint]
    inner = typing.get_args(args[0]) if typing.get_origin(args[0]) is list else args
    return inner[0] in (int, float)


def test_every_numeric_key_is_bounded_or_listed_as_no_work():
    numeric = {name for name, k in KEYS.items() if _is_numeric(k.hint)}
    assert len(numeric) > 40, "too few numeric keys found: the schema's annotations changed"
    unbounded = numeric - set(BOUNDED)
    assert unbounded <= set(NOT_WORK), (
        f"keys that may set a generation's work with no upper bound in their declaration: {sorted(unbounded - set(NOT_WORK))}"
    )
    assert set(NOT_WORK) <= unbounded, f"bounded or gone, drop from NOT_WORK: {sorted(set(NOT_WORK) - unbounded)}"


def test_every_float_key_fits_a_float32():
    """Each float key's declared range lies within float32's (torch holds the values as float32)."""
    big = float(np.finfo(np.float32).max)
    floats = [k for k in KEYS if _float_key(k)]
    assert len(floats) > 10, "too few float keys found: the schema's annotations changed"
    for name in floats:
        spec = KEYS[name].spec
        hi = spec.max if spec.max is not None else spec.lt
        lo = spec.min if spec.min is not None else spec.gt
        assert hi is not None and hi <= big, f"{name}: no upper bound within float32 ({hi})"
        assert lo is not None and lo >= -big, f"{name}: no lower bound within float32 ({lo})"


def _with(cfg: RunConfig, key: str, value) -> RunConfig:
    *path, last = key.split(".")
    node = cfg
    for part in path:
        node = getattr(node, part)
    setattr(node, last, [value] if isinstance(getattr(node, last), list) else value)
    return cfg


def _float_key(key: str) -> bool:
    hint = KEYS[key].hint
    return float in typing.get_args(hint) or hint is float or hint == list[float]


@pytest.mark.parametrize("key", BOUNDED)
def test_each_bound_names_the_key_and_its_range(key):
    spec = KEYS[key].spec
    hi = spec.max if spec.max is not None else spec.lt
    over = float(hi) * 10 if _float_key(key) else int(hi) + 1
    with pytest.raises(ConfigError) as err:
        validate(_with(compose_run([]), key, over))
    message = str(err.value)
    shown = f"{hi:g}" if isinstance(hi, float) else str(hi)
    assert message.startswith(f"invalid config: {key}=") and f", {shown}" in message, message
    if spec.max is not None:  # at its bound the key passes its own check (a rule may still refuse the combination)
        at = float(hi) if _float_key(key) else int(hi)
        C.check_key(KEYS[key], [at] if isinstance(KEYS[key].default, list) else at)


@pytest.mark.parametrize(
    "override,message",
    [  # written by hand from the declarations in pbrl/config/schema.py
        ("task.population=4097", "task.population=4097; allowed: an integer in [1, 4096]"),
        ("model.ensemble=65", "model.ensemble=65; allowed: an integer in [1, 64]"),
        ("task.hidden=[16,5000]", "task.hidden=[16, 5000]; allowed: a list of 1 to 16 integers in [1, 4096]"),
        ("task.hidden=[]", "task.hidden=[]; allowed: a list of 1 to 16 integers in [1, 4096]"),
        ("log.chunk_size=1000", "log.chunk_size=1000; allowed: an integer in [1024, 1073741824]"),
        ("schedule.episodes_per_preference=0", "schedule.episodes_per_preference=0.0; allowed: a number in (0, 1e+09]"),
        ("teacher.gamma=0", "teacher.gamma=0.0; allowed: a number in (0, 1]"),
        ("model.dropout=1", "model.dropout=1.0; allowed: a number in [0, 1)"),
        ("condition.history=2000", "condition.history=2000; allowed: null (task.history) or an integer in [1, 1024]"),
        (
            "teacher.grades=[0.5,0.1]",
            "teacher.grades=[0.5, 0.1]; allowed: [] or a list of 1 to 3 strictly increasing numbers in [0, 3.40282e+38]",
        ),
        ("teacher.beta=nan", "teacher.beta=nan; allowed: a finite number, or inf"),
        ("task.sigma=inf", "task.sigma=inf; allowed: a finite number"),
        ("query.name=best", "query.name='best'; allowed: uniform, disagreement, entropy"),
        # floats beyond what a float32 holds (issue 28): torch's Adam raised an overflow traceback for lr=1e39
        ("train.lr=1e39", "train.lr=1e+39; allowed: a number in (0, 3.40282e+38]"),
        (
            "teacher.skip_below=-1e39",
            "teacher.skip_below=-1e+39; allowed: null (never) or a number in [-3.40282e+38, 3.40282e+38]",
        ),
        (
            "teacher.timeout_s=1e10",
            "teacher.timeout_s=10000000000.0; allowed: null (wait forever) or a number in (0, 1e+09]",
        ),
        (
            "teacher.beta=1e39",
            "teacher.beta=1e+39; allowed: a number in (0, 3.40282e+38], or inf (the teacher always prefers the higher return)",
        ),
        (
            "teacher.grades=[0.1,1e39]",
            "teacher.grades=[0.1, 1e+39]; allowed: [] or a list of 1 to 3 strictly increasing numbers in [0, 3.40282e+38]",
        ),
    ],
)
def test_a_keys_own_check_says_what_it_allows(override, message):
    with pytest.raises(ConfigError) as err:
        validate(compose_run([override]))
    assert str(err.value) == f"invalid config: {message}"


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
