"""Run one experiment into the Hydra job directory (log.mcap beside .hydra/).

python -m pipelines.train task=pendulum_xy condition=return_model seed=3
python -m pipelines.train -m task=copy_memory,pendulum_xy seed=0,1,2
"""

from __future__ import annotations

import os
import signal
import sys

if __name__ == "__main__":  # Ctrl-C while torch and Hydra load: one line, not the import's traceback

    def _interrupted_loading(signum, frame):
        os.write(2, b"interrupted (SIGINT) before the run started: nothing was written\n")
        os._exit(130)

    signal.signal(signal.SIGINT, _interrupted_loading)

import contextlib
import dataclasses
import errno
import logging
import time
from pathlib import Path

import hydra
import hydra._internal.utils as _hydra_utils
from hydra.core.hydra_config import HydraConfig
from hydra.core.utils import JobReturn, JobStatus
from hydra.types import RunMode
from omegaconf import DictConfig, OmegaConf

from pbrl.config import ConfigError, RunConfig
from pbrl.job.checkpoint import CheckpointError
from pbrl.job.directory import AlreadyComplete
from pbrl.job.lock import LockError, remove_unheld
from pbrl.loop import NonFiniteError, RunInterrupted, run
from pipelines import typos
from pipelines.config_store import register, require_env_id

log = logging.getLogger("pbrl")
register()


def to_run_config(cfg: DictConfig) -> RunConfig:
    """The typed config; ConfigError naming any key the schema does not have (`+foo=1` adds one), or
    task.env_id when task=gym has none."""
    unknown = _unknown_keys(cfg, RunConfig)
    if unknown:
        raise ConfigError(typos.unknown_key(unknown[0], typos.schema_keys()))
    require_env_id(cfg)
    return OmegaConf.to_object(cfg)


def _unknown_keys(node: DictConfig, schema: type, prefix: str = "") -> list[str]:
    fields = {f.name for f in dataclasses.fields(schema)}
    out = []
    for key in node.keys():
        name = f"{prefix}{key}"
        if key not in fields:
            out.append(name)
            continue
        if OmegaConf.is_missing(node, key) or OmegaConf.is_interpolation(node, key):
            continue  # a value still to come: no keys of its own to check, and reading it would resolve it
        child = node[key]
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


def _cause_in(err: BaseException | None, kind: type, depth: int = 6) -> BaseException | None:
    """The `kind` error behind `err` (itself, or what caused it: Hydra wraps a read-only train.log in a
    ValueError, OmegaConf a resolver's ConfigError); None if there is none. An OSError without errno
    (Hydra's MissingConfigException) is not one; a context the raiser suppressed (`from None`) is not
    followed, except OmegaConf's: it sets the cause to None unless OC_CAUSE=1, which suppresses the context."""
    while err is not None and depth > 0:
        if isinstance(err, kind) and (kind is not OSError or err.errno is not None):
            return err
        follow = not err.__suppress_context__ or type(err).__module__.startswith("omegaconf.")
        err, depth = err.__cause__ or (err.__context__ if follow else None), depth - 1
    return None


class JobFailed(Exception):
    """A job of a multirun failed with a one-line error (`line`). The job raises it instead of
    printing; the sweep's own process prints it once (without Hydra's "Error executing job"), runs
    the sweep's other jobs, and exits with `code` at the end. Pickles across launchers."""

    def __init__(self, line: str, code: int = 2):
        super().__init__(line, code)
        self.line, self.code = line, code

    def __str__(self) -> str:
        return self.line


_failed_jobs: list[JobFailed] = []  # in the sweep's process: the jobs reported so far


def _fail(line: str, code: int = 2):
    """Print `line` and exit with `code`; in a multirun, raise JobFailed for the sweep to report."""
    if HydraConfig.get().mode == RunMode.MULTIRUN:
        raise JobFailed(line, code)
    print(line, file=sys.stderr)
    sys.exit(code)


def _report_failed_job(prop: property) -> property:
    """JobReturn.return_value: a job that failed with JobFailed prints its line once and returns None,
    so that the sweeper goes on; any other failure is Hydra's as before."""

    def return_value(self):
        if self.status == JobStatus.FAILED and isinstance(self._return_value, JobFailed):
            if self._return_value.code not in _STOP_CODES.values():  # a stopped job: the worker logged it
                print(self._return_value.line, file=sys.stderr)
            _failed_jobs.append(self._return_value)
            return None
        return prop.fget(self)

    return_value._pbrl = True
    return property(return_value, prop.fset)


def _one_line_errors(report):
    """Hydra prints a traceback for any exception, its own job-directory set-up included; an OSError,
    or a ConfigError from a resolver (`pbrl.path_part`), becomes one line and exit code 2 instead
    (HYDRA_FULL_ERROR=1 keeps the traceback). A multirun whose jobs failed exits non-zero."""

    def run_and_report(func):
        def guarded():
            try:
                result = func()
            except Exception as err:
                os_error, config_error = _cause_in(err, OSError), _cause_in(err, ConfigError)
                if os.environ.get("HYDRA_FULL_ERROR") == "1":
                    raise
                composition = typos.line(err)  # a typo in a key or a group option: the nearest valid one
                if composition is not None:
                    print(f"error: {composition}", file=sys.stderr)
                    sys.exit(2)
                if os_error is not None or config_error is not None:
                    print(
                        os_error_line(os_error) if os_error is not None else f"error: {config_error}", file=sys.stderr
                    )
                    sys.exit(2)
                if type(err).__module__.startswith("ray."):  # the launcher lost a job (a worker or node died)
                    print(
                        f"error: {type(err).__name__}: {str(err).strip().splitlines()[0]} (run the sweep again: "
                        "complete jobs are skipped, the others resume)",
                        file=sys.stderr,
                    )
                    sys.exit(1)
                raise
            if _sweep_stopped:
                print(
                    f"interrupted ({_sweep_stopped[0]}): the sweep's jobs stopped at a checkpoint; run it again to resume",
                    file=sys.stderr,
                )
                sys.exit(_STOP_CODES[_sweep_stopped[0]])
            if _failed_jobs:
                sys.exit(max(job.code for job in _failed_jobs))
            return result

        return report(guarded)

    return run_and_report


logging.raiseExceptions = False  # a full disk under train.log must not print the logging module's tracebacks
if not getattr(_hydra_utils.run_and_report, "_pbrl", False):
    _hydra_utils.run_and_report = _one_line_errors(_hydra_utils.run_and_report)
    _hydra_utils.run_and_report._pbrl = True
if not getattr(JobReturn.return_value.fget, "_pbrl", False):
    JobReturn.return_value = _report_failed_job(JobReturn.return_value)


def _write_hydra_dir(task_cfg: DictConfig, out_dir: Path) -> None:
    """What Hydra writes into <job dir>/.hydra (config.yaml, hydra.yaml, overrides.yaml), written by
    the run once the job directory's decision is made: a run that is refused or skipped leaves the
    folder's .hydra/ as it was (conf/train.yaml sets hydra.output_subdir to null for this)."""
    hydra_cfg = HydraConfig.instance().cfg  # {"hydra": ...}, as Hydra saves it
    folder = out_dir / ".hydra"
    folder.mkdir(parents=True, exist_ok=True)
    for name, node in (
        ("config.yaml", task_cfg),
        ("hydra.yaml", hydra_cfg),
        ("overrides.yaml", hydra_cfg.hydra.overrides.task),
    ):
        (folder / name).write_text(OmegaConf.to_yaml(node), encoding="utf-8")


_IMPORTED_NS = time.time_ns()  # before Hydra makes any job directory of this process


def _made_for_this_run(out_dir: Path) -> bool:
    """Hydra made `out_dir` for this run: it is empty and was changed after this module was imported (a
    folder someone made before, or that holds anything, is not)."""
    try:
        return not any(out_dir.iterdir()) and out_dir.stat().st_ctime_ns >= _IMPORTED_NS
    except OSError:
        return False


def _refused(out_dir: Path, made: bool, line: str):
    """A refused run leaves its folder as it was: one Hydra made for it alone is removed again (with the lock
    file the refusal may have left there, unless another run holds it, and only if nothing else is in
    it); then the one line."""
    if made:
        remove_unheld(out_dir)
        with contextlib.suppress(OSError):
            out_dir.rmdir()
    _fail(line)


@hydra.main(version_base="1.3", config_path="../conf", config_name="train")
def main(cfg: DictConfig) -> None:
    out_dir = Path(HydraConfig.get().runtime.output_dir)
    made = _made_for_this_run(out_dir)
    if _worker_stopped:  # this joblib worker's sweep was interrupted: its remaining jobs do not start
        signal_name = _worker_stopped[0]
        _refused(out_dir, made, f"not started: the sweep was interrupted ({signal_name})", _STOP_CODES[signal_name])
    try:
        summary = run(to_run_config(cfg), out_dir, on_start=lambda job: _write_hydra_dir(cfg, out_dir))
    except AlreadyComplete as err:
        log.info("skipped: %s", err)
        return
    except OSError as err:
        if err.filename is None:  # a write on an open file names no path: the job directory it is in
            err.filename = str(out_dir)
        _refused(out_dir, made, os_error_line(err))
    except (LockError, ConfigError, CheckpointError) as err:
        _refused(out_dir, made, f"error: {err}")  # printed, not logged: a refused run leaves no train.log
    except NonFiniteError as err:
        _fail(f"error: {err}")
    except RunInterrupted as err:
        for sig in (signal.SIGINT, signal.SIGTERM):  # stopping: a further signal must not raise on the way out
            signal.signal(sig, signal.SIG_IGN)
        log.warning("%s", err)
        if err.signal == "SIGUSR2":  # submitit's requeue signal: pbrl has stopped; submitit requeues the task
            _hand_over_sigusr2(str(err))
        code = {"SIGTERM": 143, "SIGUSR2": 140}.get(err.signal, 130)  # 128 + the signal's number
        if _in_joblib_worker():  # a SystemExit would reach the sweep, whose joblib then kills the other workers
            _worker_stopped.append(err.signal)
            raise JobFailed(str(err), code) from None
        sys.exit(code)
    except KeyboardInterrupt:  # Ctrl-C before the stop handlers (checking the config, loading torch)
        _refused(out_dir, made, "interrupted (SIGINT) before the run started: nothing was written", 130)
    log.info(
        "done: %d generations, %d training + %d eval episodes, %d preferences, mean-of-best-8 %.4f, %.1f s -> %s",
        summary.generations,
        summary.episodes,
        summary.eval_episodes,
        summary.preferences,
        summary.mean_best8,
        summary.wall_s,
        summary.log_path,
    )


_STOP_CODES = {"SIGINT": 130, "SIGTERM": 143}
_worker_stopped: list[str] = []  # in a joblib worker: the signal that interrupted one of its jobs (no later job starts)
_sweep_stopped: list[str] = []  # in a joblib sweep's own process: the stop signals it received while its jobs ran


def _in_joblib_worker() -> bool:
    cfg = HydraConfig.get()
    return cfg.mode == RunMode.MULTIRUN and "joblib" in str(cfg.launcher.get("_target_", ""))


def _stop_after_the_jobs(launch):
    """hydra-joblib-launcher's launch, with SIGINT and SIGTERM noted instead of raised: on a KeyboardInterrupt
    joblib kills its workers, cutting the logs of jobs that are stopping without their end record. The workers
    get the terminal's Ctrl-C too and stop at a checkpoint; the sweep then exits with one line (`_one_line_errors`)."""

    def launch_then_stop(*args, **kwargs):
        previous = {sig: signal.signal(sig, _note_stop) for sig in _STOP_SIGNALS}
        try:
            return launch(*args, **kwargs)
        finally:
            for sig, handler in previous.items():
                signal.signal(sig, handler)

    launch_then_stop._pbrl = True
    return launch_then_stop


_STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


def _note_stop(signum, frame) -> None:
    _sweep_stopped.append(signal.Signals(signum).name)


def _patch_joblib_launcher() -> None:
    try:
        from hydra_plugins.hydra_joblib_launcher import _core
    except ImportError:  # the joblib extra is not installed
        return
    if not getattr(_core.launch, "_pbrl", False):
        _core.launch = _stop_after_the_jobs(_core.launch)


def _hand_over_sigusr2(stopped: str) -> None:
    """Call the SIGUSR2 handler that was installed before the run (submitit's checkpoint-and-requeue,
    pbrl.job.signals): it requeues the task and exits, or raises where it will not requeue (a task timed
    out more often than max_num_timeout), which ends the job with one line."""
    handler = signal.getsignal(signal.SIGUSR2)
    if callable(handler):
        try:
            handler(signal.SIGUSR2, None)
        except Exception as err:
            _fail(f"error: {stopped}; not requeued: {err}", 140)


if __name__ == "__main__":
    signal.signal(signal.SIGINT, signal.default_int_handler)  # from here on, Ctrl-C is handled in Python
    _patch_joblib_launcher()
    try:
        main()
    except KeyboardInterrupt:  # Ctrl-C while Hydra composes the config or sets up the job
        print("interrupted (SIGINT) before the run started: nothing was written", file=sys.stderr)
        sys.exit(130)
