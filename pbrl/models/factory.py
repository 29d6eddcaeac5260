"""The run's selection signal, chosen from its config: the one module that knows every kind.

TrueReturn     conditions without a model (true_return, no_memory): pbrl/models/return_model.py
ReturnModel    pairs (the paper): pbrl/models/return_model.py
RankingModel   rankings of query.k > 2 episodes: pbrl/models/shaped.py
GradedModel    graded pairs (teacher.grades): pbrl/models/shaped.py
"""

from __future__ import annotations

import numpy as np

from pbrl.config import RunConfig
from pbrl.models.return_model import ReturnModel, SelectionSignal, TrueReturn
from pbrl.models.shaped import GradedModel, RankingModel


def make(
    cfg: RunConfig, obs_dim: int, act_dim: int, steps: int, rng: dict[str, np.random.Generator]
) -> SelectionSignal:
    """The condition's signal; a model draws its initial weights and dropout seed from `rng`."""
    if cfg.model_spec is None:
        return TrueReturn()
    if cfg.query.k > 2:
        return RankingModel(cfg, obs_dim, act_dim, steps, rng)
    if cfg.teacher.grades:
        return GradedModel(cfg, obs_dim, act_dim, steps, rng)
    return ReturnModel(cfg, obs_dim, act_dim, steps, rng)
