"""`validate(cfg)`: every key against what its declaration allows (pbrl.config.schema), then the rules
across keys and the derived limits (pbrl.config.rules); the first bad key raises ConfigError naming it,
before any compute."""

from __future__ import annotations

from functools import cache

from pbrl.config.builtin_tasks import BUILTIN, TaskEnv
from pbrl.config.keys import Key, check_key, keys
from pbrl.config.rules import RULES
from pbrl.config.schema import RunConfig


@cache
def run_keys() -> tuple[Key, ...]:
    """Every leaf key of the run configuration, in schema order."""
    return tuple(keys(RunConfig))


def get(cfg, name: str):
    """The value of the dotted key `name` (`task.return_model.channels`) in a config."""
    for part in name.split("."):
        cfg = getattr(cfg, part)
    return cfg


def validate(cfg: RunConfig) -> RunConfig:
    """Raise ConfigError naming the first bad key; return cfg unchanged when all is well. A built-in
    task's sizes are known here; a gymnasium env's once it is inspected (validate_size, pbrl.loop.run)."""
    for k in run_keys():
        check_key(k, get(cfg, k.name))
    for r in RULES:
        if not r.sized:
            r.check(cfg)
    if not cfg.task.env_id:
        validate_size(cfg, BUILTIN[cfg.task.name].steps, BUILTIN[cfg.task.name].obs_dim, BUILTIN[cfg.task.name].act_dim)
    return cfg


def validate_size(cfg: RunConfig, steps: int, obs_dim: int, act_dim: int) -> None:
    """The limits that need the task's episode length and dimensions: episode steps, policy
    multiply-adds and model activations per generation. ConfigError naming the keys, before any compute."""
    task = TaskEnv("", steps=steps, obs_dim=obs_dim, act_dim=act_dim)
    for r in RULES:
        if r.sized:
            r.check(cfg, task)
