"""Typed run configuration. Hydra composes it in `pipelines/`; this package only sees dataclasses.

- `schema`: the dataclasses; each key declared once with its default, allowed values and meaning (`keys.key`);
- `rules`: the rules across keys and the derived limits on a generation's work, each with its words;
- `checks`: `validate(cfg)`, which checks every value before any compute is spent and names the offending key;
- `choices`, `builtin_tasks`: the string keys' allowed values and the built-in tasks' table, which the
  code acting on them imports from here (no torch, no gymnasium: analysis imports pbrl.config).
"""

from __future__ import annotations

import dataclasses

from pbrl.config.checks import get, run_keys, validate, validate_size
from pbrl.config.choices import INITS, MODEL_INPUTS, MODEL_VARIANTS
from pbrl.config.keys import ConfigError, Key, Spec, check_key, check_path_part, describe
from pbrl.config.rules import RULES, TASKS, owed, queries_per_generation
from pbrl.config.schema import (
    SEED_MAX,
    BudgetConfig,
    CheckpointConfig,
    ConditionConfig,
    EvalConfig,
    LogConfig,
    ModelConfig,
    ModelSpecConfig,
    ModelTrainConfig,
    QueryConfig,
    RunConfig,
    ScheduleConfig,
    TaskConfig,
    TeacherConfig,
)

PATH_KEYS = tuple(k.name for k in run_keys() if k.spec.path)  # config strings that become part of a path

__all__ = [
    "INITS",
    "MODEL_INPUTS",
    "MODEL_VARIANTS",
    "PATH_KEYS",
    "RULES",
    "SEED_MAX",
    "TASKS",
    "BudgetConfig",
    "CheckpointConfig",
    "ConditionConfig",
    "ConfigError",
    "EvalConfig",
    "Key",
    "LogConfig",
    "ModelConfig",
    "ModelSpecConfig",
    "ModelTrainConfig",
    "QueryConfig",
    "RunConfig",
    "ScheduleConfig",
    "Spec",
    "TaskConfig",
    "TeacherConfig",
    "check_key",
    "check_path_part",
    "describe",
    "get",
    "owed",
    "queries_per_generation",
    "run_keys",
    "to_dict",
    "validate",
    "validate_size",
]


def to_dict(cfg: RunConfig) -> dict:
    return dataclasses.asdict(cfg)
