"""Run one experiment into the Hydra job directory (log.mcap beside .hydra/).

    python -m pipelines.train task=pendulum_xy condition=return_model seed=3
    python -m pipelines.train -m task=copy_memory,pendulum_xy seed=0,1,2
"""

from __future__ import annotations

import logging
import sys
from pathlib import Path

import hydra
from hydra.core.hydra_config import HydraConfig
from hydra.types import RunMode
from omegaconf import DictConfig, OmegaConf

from pbrl.checkpoint import CheckpointError
from pbrl.config import ConfigError, RunConfig
from pbrl.jobdir import AlreadyComplete
from pbrl.train import NonFiniteError, RunInterrupted, run
from pipelines.config_store import register

log = logging.getLogger("pbrl")
register()


def to_run_config(cfg: DictConfig) -> RunConfig:
    return OmegaConf.to_object(cfg)


@hydra.main(version_base="1.3", config_path="../conf", config_name="train")
def main(cfg: DictConfig) -> None:
    out_dir = Path(HydraConfig.get().runtime.output_dir)
    try:
        summary = run(to_run_config(cfg), out_dir)
    except AlreadyComplete as err:
        log.info("skipped: %s", err)
        return
    except (ConfigError, CheckpointError, NonFiniteError) as err:
        log.error("%s", err)
        if HydraConfig.get().mode == RunMode.MULTIRUN:
            raise  # Hydra marks the job failed, runs the sweep's other jobs, then exits non-zero
        sys.exit(2)
    except RunInterrupted as err:
        log.warning("%s", err)
        sys.exit(143 if err.signal == "SIGTERM" else 130)
    if summary.resumed_from is not None:
        log.info("resumed from the checkpoint at generation %d", summary.resumed_from)
    log.info(
        "done: %d generations, %d training + %d eval episodes, %d preferences, mean-of-best-8 %.4f, %.1f s -> %s",
        summary.generations, summary.episodes, summary.eval_episodes, summary.preferences,
        summary.mean_best8, summary.wall_s, summary.log_path,
    )  # fmt: skip


if __name__ == "__main__":
    main()
