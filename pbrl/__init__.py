"""pbrl: evolutionary preference-based RL for partially observable environments (Fülle et al. 2023)."""

__version__ = "0.1.0"

import pbrl.log.schema  # noqa: F401
from pbrl import tasks as envs  # noqa: F401  (registers pbrl/CopyMemory-v0 and pbrl/PendulumXY-v0)

_ARTIFACTS = ("load_model", "load_policy")  # what a run learned, from its log (pbrl.job.artifacts)


def __getattr__(name: str):
    # PEP 562: the artifact loaders on first use, so `import pbrl` (every analysis command) need not import them
    if name in _ARTIFACTS:
        from pbrl.job import artifacts

        return getattr(artifacts, name)
    raise AttributeError(f"module 'pbrl' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted([*globals(), *_ARTIFACTS])
