"""What the method loop (pbrl/loop.py) works with: `Parts`, fixed for the run, and `LoopState`,
what changes from one generation to the next (and what a checkpoint keeps of it)."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import gymnasium as gym
import numpy as np

from pbrl.config import RunConfig
from pbrl.evolution.policy import PolicySpec
from pbrl.feedback.teacher import Teacher
from pbrl.job.signals import StopRequest
from pbrl.log.writer import RunLog
from pbrl.models.return_model import SelectionSignal
from pbrl.tasks.registry import TaskEnv


@dataclass(frozen=True)
class Parts:
    """What every generation uses, made once by the supervisor (pbrl/supervisor.py)."""

    cfg: RunConfig
    spec: PolicySpec
    task: TaskEnv
    rng: dict[str, np.random.Generator]  # the run's named streams (pbrl/rng.py)
    train_env: gym.vector.VectorEnv  # children + parents episodes at once
    eval_env: gym.vector.VectorEnv  # eval.n_best episodes at once
    signal: SelectionSignal  # what the GA selects on, and what learns from the teacher's answers
    teacher: Teacher
    log: RunLog
    stop: StopRequest  # the run's SIGTERM / Ctrl-C request


@dataclass(frozen=True)
class LoopState:
    """The GA loop's state between generations."""

    generation: int  # the next generation to run
    parents: np.ndarray  # (P, D) float32, best first
    parent_ids: np.ndarray  # (P,) int64
    next_id: int
    episode: int  # episodes logged so far, eval included
    train_episodes: int
    preferences: int
    mean_best8: float
    # (P,) the parents' selection signals, for the artifacts (pbrl.job.artifacts); not checkpointed:
    # None until this process has run a generation (nothing is kept before one).
    parent_signals: np.ndarray | None = field(default=None, compare=False)

    def checkpointed(self) -> dict:
        """The fields a checkpoint keeps (pbrl.job.checkpoint.save), by name."""
        values = asdict(self)
        values.pop("parent_signals")
        return values
