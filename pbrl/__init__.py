"""pbrl: evolutionary preference-based RL for partially observable environments (Fülle et al. 2023)."""

__version__ = "0.1.0"

import pbrl.log.schema  # noqa: F401
from pbrl import tasks as envs  # noqa: F401  (registers pbrl/CopyMemory-v0 and pbrl/PendulumXY-v0)
from pbrl.job.artifacts import load_model, load_policy  # noqa: F401  (what a run learned, from its log)
