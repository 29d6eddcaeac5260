"""Typed run configuration. Hydra composes it in `pipelines/`; this package only sees dataclasses.

`validate(cfg)` checks every value before any compute is spent and names the offending key.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Optional

INITS = ("normal_0.01", "cited_code")  # pbrl.models.tcn.INITS, without importing torch here
TASKS = ("copy_memory", "pendulum_xy")
CONDITIONS = ("return_model", "reward_model", "true_return", "no_memory")
SELECTIONS = ("model", "true_return")
MODEL_VARIANTS = ("return_model", "reward_model")


class ConfigError(ValueError):
    """A config value is invalid; the message names the key, the value and what is allowed."""


@dataclass
class ModelSpecConfig:
    """Size of one TCN (Table 1): neurons per layer, number of levels L, kernel size K."""

    channels: int = 4
    levels: int = 2
    kernel_size: int = 7


@dataclass
class TaskConfig:
    """One task with its Table 1 hyperparameters."""

    name: str = "copy_memory"
    history: int = 4  # policy history length H
    hidden: list[int] = field(default_factory=lambda: [16, 16])
    sigma: float = 0.03  # mutation standard deviation
    population: int = 16
    children: int = 16
    return_model: ModelSpecConfig = field(default_factory=ModelSpecConfig)
    reward_model: ModelSpecConfig = field(default_factory=lambda: ModelSpecConfig(10, 2, 1))


@dataclass
class ConditionConfig:
    """One experimental condition of section 4.2.

    selection: what the GA selects on: `model` (predicted return) or `true_return`.
    model: which of the task's TCN sizes is trained (`return_model`, `reward_model`); null without one.
    history: overrides the task's history length (1 = the memoryless policy); null keeps it.
    """

    name: str = "return_model"
    selection: str = "model"
    model: Optional[str] = "return_model"
    history: Optional[int] = None


@dataclass
class ModelConfig:
    """How the task's TCN starts and trains (README, "Choices"; the sizes are in the task).

    init: `normal_0.01` (every convolution and head weight N(0, 0.01)) or `cited_code` (what Bai et
    al.'s code effectively does: PyTorch's default for the weight-normed convolutions, N(0, 0.01)
    for the 1x1 downsample and the head). dropout: after each ReLU of a block, training only.
    """

    init: str = "normal_0.01"
    dropout: float = 0.0


@dataclass
class BudgetConfig:
    episodes: int = 100_000  # training episodes (children + parents); eval episodes not counted


@dataclass
class ModelTrainConfig:
    """Bradley-Terry training of the return model on minibatches from the preference buffer."""

    lr: float = 3e-3
    batch_size: int = 16  # preference pairs per minibatch, drawn uniformly with replacement
    steps_per_generation: int = 0  # gradient steps in the training round after each generation ...
    steps_per_preference: int = 1  # ... plus this many per preference asked in that generation


@dataclass
class ScheduleConfig:
    """Early-stopping query schedule (README, "Query schedule").

    Each generation asks preferences one at a time and stops once the model has predicted
    `patience` fresh ones in a row correctly, or after `max_per_generation`.
    """

    patience: int = 2
    max_per_generation: int = 16


@dataclass
class EvalConfig:
    n_best: int = 8  # policies re-run on fresh episodes after each generation


@dataclass
class LogConfig:
    chunk_size: int = 1 << 20  # bytes per MCAP chunk before it is closed (also closed every generation)
    compression: str = "zstd"
    progress: bool = True


@dataclass
class CheckpointConfig:
    every: int = 200  # generations between checkpoints (and one at SIGTERM / Ctrl-C / a failure)


@dataclass
class RunConfig:
    seed: int = 0
    threads: int = 1  # torch intra-op threads; 1 so that parallel jobs do not oversubscribe cores
    task: TaskConfig = field(default_factory=TaskConfig)
    condition: ConditionConfig = field(default_factory=ConditionConfig)
    budget: BudgetConfig = field(default_factory=BudgetConfig)
    model: ModelConfig = field(default_factory=ModelConfig)
    train: ModelTrainConfig = field(default_factory=ModelTrainConfig)
    schedule: ScheduleConfig = field(default_factory=ScheduleConfig)
    eval: EvalConfig = field(default_factory=EvalConfig)
    log: LogConfig = field(default_factory=LogConfig)
    checkpoint: CheckpointConfig = field(default_factory=CheckpointConfig)

    @property
    def history(self) -> int:
        return self.condition.history if self.condition.history is not None else self.task.history

    @property
    def model_spec(self) -> Optional[ModelSpecConfig]:
        return None if self.condition.model is None else getattr(self.task, self.condition.model)

    @property
    def episodes_per_generation(self) -> int:
        return self.task.children + self.task.population

    @property
    def generations(self) -> int:
        return self.budget.episodes // self.episodes_per_generation


def _check(ok: bool, key: str, value, allowed: str) -> None:
    if not ok:
        raise ConfigError(f"invalid config: {key}={value!r}; allowed: {allowed}")


def validate(cfg: RunConfig) -> RunConfig:
    """Raise ConfigError naming the first bad key; return cfg unchanged when all is well."""
    t, c = cfg.task, cfg.condition
    _check(isinstance(cfg.seed, int) and cfg.seed >= 0, "seed", cfg.seed, "an integer >= 0")
    _check(cfg.threads >= 1, "threads", cfg.threads, "an integer >= 1")
    _check(t.name in TASKS, "task.name", t.name, ", ".join(TASKS))
    _check(t.history >= 1, "task.history", t.history, "an integer >= 1")
    _check(len(t.hidden) >= 1 and all(h >= 1 for h in t.hidden), "task.hidden", t.hidden, "a non-empty list of integers >= 1")
    _check(t.sigma > 0, "task.sigma", t.sigma, "a number > 0")
    _check(t.population >= 1, "task.population", t.population, "an integer >= 1")
    _check(t.children >= 1, "task.children", t.children, "an integer >= 1")
    for variant in MODEL_VARIANTS:
        m = getattr(t, variant)
        _check(m.channels >= 1, f"task.{variant}.channels", m.channels, "an integer >= 1")
        _check(m.levels >= 1, f"task.{variant}.levels", m.levels, "an integer >= 1")
        _check(m.kernel_size >= 1, f"task.{variant}.kernel_size", m.kernel_size, "an integer >= 1")
    _check(c.name in CONDITIONS, "condition.name", c.name, ", ".join(CONDITIONS))
    _check(c.selection in SELECTIONS, "condition.selection", c.selection, ", ".join(SELECTIONS))
    if c.selection == "model":
        _check(c.model in MODEL_VARIANTS, "condition.model", c.model, ", ".join(MODEL_VARIANTS))
    else:
        _check(c.model is None, "condition.model", c.model, "null when condition.selection is true_return")
    _check(c.history is None or c.history >= 1, "condition.history", c.history, "null or an integer >= 1")
    _check(cfg.model.init in INITS, "model.init", cfg.model.init, ", ".join(INITS))
    _check(0.0 <= cfg.model.dropout < 1.0, "model.dropout", cfg.model.dropout, "a number in [0, 1)")
    _check(cfg.budget.episodes > 0, "budget.episodes", cfg.budget.episodes, "an integer > 0")
    _check(
        cfg.budget.episodes >= cfg.episodes_per_generation,
        "budget.episodes",
        cfg.budget.episodes,
        f"at least one generation ({cfg.episodes_per_generation} episodes = task.children + task.population)",
    )
    _check(cfg.train.lr > 0, "train.lr", cfg.train.lr, "a number > 0")
    _check(cfg.train.batch_size >= 1, "train.batch_size", cfg.train.batch_size, "an integer >= 1")
    _check(cfg.train.steps_per_generation >= 0, "train.steps_per_generation", cfg.train.steps_per_generation, "an integer >= 0")
    _check(cfg.train.steps_per_preference >= 0, "train.steps_per_preference", cfg.train.steps_per_preference, "an integer >= 0")
    _check(cfg.schedule.patience >= 1, "schedule.patience", cfg.schedule.patience, "an integer >= 1")
    _check(
        cfg.schedule.max_per_generation >= cfg.schedule.patience,
        "schedule.max_per_generation",
        cfg.schedule.max_per_generation,
        f"an integer >= schedule.patience ({cfg.schedule.patience})",
    )
    _check(
        1 <= cfg.eval.n_best <= t.population, "eval.n_best", cfg.eval.n_best, f"an integer in [1, task.population={t.population}]"
    )
    _check(cfg.checkpoint.every >= 1, "checkpoint.every", cfg.checkpoint.every, "an integer >= 1")
    _check(cfg.log.chunk_size >= 1024, "log.chunk_size", cfg.log.chunk_size, "an integer >= 1024")
    _check(cfg.log.compression in ("zstd", "lz4", "none"), "log.compression", cfg.log.compression, "zstd, lz4, none")
    return cfg


def to_dict(cfg: RunConfig) -> dict:
    return dataclasses.asdict(cfg)
