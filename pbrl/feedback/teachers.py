"""The run's teacher, chosen from cfg.teacher: the one module that knows every kind.

synthetic   B-Pref's scripted teacher (every name but `human`): pbrl/feedback/teacher.py
human       a person on the local labelling page: pbrl/feedback/human (the `human` extra), imported
            only here and only for teacher=human, so a run without it never needs its packages
"""

from __future__ import annotations

import importlib

import numpy as np

from pbrl.config import RunConfig
from pbrl.feedback.teacher import SyntheticTeacher, Teacher


def make(cfg: RunConfig, rng: np.random.Generator) -> Teacher:
    """The run's teacher (pbrl/feedback/teacher.py's interface); the synthetic one draws from `rng`.
    `human` imports pbrl.feedback.human, whose `make(cfg: RunConfig)` returns a HumanTeacher."""
    if cfg.teacher.name == "human":
        try:
            human = importlib.import_module("pbrl.feedback.human")
        except ModuleNotFoundError as err:
            raise RuntimeError(
                "teacher=human needs pbrl.feedback.human (issue 10), which is not installed in this pbrl"
            ) from err
        return human.make(cfg)
    return SyntheticTeacher(cfg.teacher, cfg.return_scale, rng)
