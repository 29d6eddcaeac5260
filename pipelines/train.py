"""Run one experiment into the Hydra job directory (log.mcap beside .hydra/).

    python -m pipelines.train task=pendulum_xy condition=return_model seed=3
    python -m pipelines.train -m task=copy_memory,pendulum_xy seed=0,1,2
"""

from __future__ import annotations

import dataclasses
import errno
import logging
import os
import sys
from pathlib import Path

import hydra
import hydra._internal.utils as _hydra_utils
from hydra.core.hydra_config import HydraConfig
from hydra.types import RunMode
from omegaconf import DictConfig, OmegaConf

from pbrl.checkpoint import CheckpointError
from pbrl.config import ConfigError, RunConfig
from pbrl.jobdir import AlreadyComplete, JobLocked
from pbrl.train import NonFiniteError, RunInterrupted, run
from pipelines.config_store import register

log = logging.getLogger("pbrl")
register()


def to_run_config(cfg: DictConfig) -> RunConfig:
    """The typed config; ConfigError naming any key the schema does not have (`+foo=1` adds one)."""
    unknown = _unknown_keys(cfg, RunConfig)
    if unknown:
        raise ConfigError(f"invalid config: unknown key{'s' if len(unknown) > 1 else ''} {', '.join(unknown)}; not in the schema (pbrl.config.RunConfig)")
    return OmegaConf.to_object(cfg)


def _unknown_keys(node: DictConfig, schema: type, prefix: str = "") -> list[str]:
    fields = {f.name for f in dataclasses.fields(schema)}
    out = []
    for key in node.keys():
        name = f"{prefix}{key}"
        if key not in fields:
            out.append(name)
            continue
        child = node._get_node(key)
        sub = OmegaConf.get_type(child) if OmegaConf.is_dict(child) else None
        if sub is not None and dataclasses.is_dataclass(sub):
            out += _unknown_keys(child, sub, f"{name}.")
    return out


def os_error_line(err: OSError) -> str:
    """One line naming the path and the cause of a file-system error."""
    code = errno.errorcode.get(err.errno, "") if err.errno else ""
    where = err.filename if err.filename is not None else "?"
    if err.filename2 is not None:
        where = f"{where} -> {err.filename2}"
    cause = err.strerror or str(err)
    if err.errno in (errno.EEXIST, errno.ENOTDIR) and err.filename is not None:
        blocking = next((p for p in [Path(err.filename), *Path(err.filename).parents] if p.is_file()), None)
        if blocking is not None:
            cause += f" ({blocking} is a file, not a directory)"
    return f"error: {where}: {cause}" + (f" [{code}]" if code else "")


def _os_error_in(err: BaseException | None, depth: int = 6) -> OSError | None:
    """The file-system error behind `err` (itself, or what caused it: Hydra wraps a read-only train.log
    in a ValueError); None if there is none. An OSError without errno (Hydra's MissingConfigException) is not one."""
    while err is not None and depth > 0:
        if isinstance(err, OSError) and err.errno is not None:
            return err
        err, depth = err.__cause__ or err.__context__, depth - 1
    return None


def _one_line_os_errors(report):
    """Hydra prints a traceback for any exception, its own job-directory set-up included; an OSError
    becomes one line and exit code 2 instead (HYDRA_FULL_ERROR=1 keeps the traceback)."""

    def run_and_report(func):
        def guarded():
            try:
                return func()
            except Exception as err:
                cause = _os_error_in(err)
                if cause is None or os.environ.get("HYDRA_FULL_ERROR") == "1":
                    raise
                print(os_error_line(cause), file=sys.stderr)
                sys.exit(2)

        return report(guarded)

    return run_and_report


logging.raiseExceptions = False  # a full disk under train.log must not print the logging module's tracebacks
if not getattr(_hydra_utils.run_and_report, "_pbrl", False):
    _hydra_utils.run_and_report = _one_line_os_errors(_hydra_utils.run_and_report)
    _hydra_utils.run_and_report._pbrl = True


@hydra.main(version_base="1.3", config_path="../conf", config_name="train")
def main(cfg: DictConfig) -> None:
    out_dir = Path(HydraConfig.get().runtime.output_dir)
    try:
        summary = run(to_run_config(cfg), out_dir)
    except AlreadyComplete as err:
        log.info("skipped: %s", err)
        return
    except JobLocked as err:
        print(f"error: {err}", file=sys.stderr)  # not logged: the job's train.log is the holder's
        if HydraConfig.get().mode == RunMode.MULTIRUN:
            raise
        sys.exit(2)
    except OSError as err:
        if err.filename is None:  # a write on an open file names no path: the job directory it is in
            err.filename = str(out_dir)
        raise  # one line, exit 2 (see _one_line_os_errors)
    except (ConfigError, CheckpointError, NonFiniteError) as err:
        log.error("%s", err)
        if HydraConfig.get().mode == RunMode.MULTIRUN:
            raise  # Hydra marks the job failed, runs the sweep's other jobs, then exits non-zero
        sys.exit(2)
    except RunInterrupted as err:
        log.warning("%s", err)
        sys.exit(143 if err.signal == "SIGTERM" else 130)
    log.info(
        "done: %d generations, %d training + %d eval episodes, %d preferences, mean-of-best-8 %.4f, %.1f s -> %s",
        summary.generations, summary.episodes, summary.eval_episodes, summary.preferences,
        summary.mean_best8, summary.wall_s, summary.log_path,
    )  # fmt: skip


if __name__ == "__main__":
    main()
