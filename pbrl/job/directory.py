"""The job directory's state machine: what the files a run (or a killed run) left there mean,
and the single step that takes each state to the next. Every step is one atomic rename or unlink,
so a kill at any moment leaves a state this module resolves again.

Files: log.mcap (L, the run's log), checkpoint.pt (C; checkpoint.pt.tmp while it is written),
log.resume.mcap (R, a resume's log, replacing L once closed), log.resume.prev.mcap (RP, the log a
resume copies from when R itself was the newest), .pbrl.lock (pbrl/job/lock.py). Every log is read
with CRC validation; a log "holds g generations" when g /generation records precede any damage or
cut and its metadata config is this run's config.

`open(dir, config)` installs the stop handlers (SIGTERM, Ctrl-C), takes the lock, then resolves:

- L complete (pbrl_end `complete`): of another config -> CheckpointError, nothing touched; else
  the leftovers of a killed commit (C, C.tmp, RP: their records are in L) are removed and
  AlreadyComplete is raised. L is never overwritten.
- C.tmp: an unfinished checkpoint write; removed (C is the previous checkpoint, intact).
- C, verified (payload digest, config digest, config): foreign or damaged -> CheckpointError naming
  the file, nothing touched. It continues from generation N; the source is the first of R, RP, L
  that holds >= N generations. R as source is renamed to RP first (it supersedes an older RP);
  an R that is not the source is a copy killed before its first checkpoint (its records are all in
  the source) and is removed. The run writes a new R, copying the source's generations < N.
  No log holds N generations (lost or damaged): every log and C are moved aside (below) and the
  run starts afresh.
- no C: L, R and RP that exist are moved aside, and the run starts afresh writing L.

Moved aside means renamed, never deleted: log.incomplete-K.mcap (cut short, interrupted, failed
or foreign), log.damaged-K.mcap (bytes that fail the CRC or structure checks), checkpoint.orphan-K.pt.

`Job.commit()` after the written log is closed: R replaces L (atomic rename), then RP is removed.
The caller then removes C.
"""

from __future__ import annotations

import json
import logging
import os
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

from pbrl.config.diff import config_diff
from pbrl.job import checkpoint
from pbrl.job.lock import JobLock, JobLocked, LockInfo, lock_holder
from pbrl.job.signals import StopRequest
from pbrl.log.reader import LogError, is_complete, read_metadata, scan_log

__all__ = ["AlreadyComplete", "Job", "JobLocked", "LockInfo", "lock_holder", "open", "prepare"]

LOG = "log.mcap"
RESUME = "log.resume.mcap"
RESUME_PREV = "log.resume.prev.mcap"
CHECKPOINT_TMP = checkpoint.NAME + ".tmp"

_log = logging.getLogger("pbrl")


class AlreadyComplete(FileExistsError):
    """The job directory already holds a complete log."""


@dataclass
class Job:
    dir: Path
    write_path: Path  # where this run writes its log
    checkpoint_path: Path
    resume_from: Path | None = None  # the log whose records before the checkpoint are kept
    payload: dict | None = None  # the checkpoint to resume from
    moved_aside: Path | None = None  # the last file moved aside (see `notes` for all)
    previous_logs: list[Path] = field(default_factory=list)  # old logs of this config, newest first,
    # that may hold records of the generation this run starts with (`start_generation`): a killed run's
    # partial generation (e.g. its /preference answers). Valid until `commit`.
    notes: list[str] = field(default_factory=list)  # what resolving the directory did, one line each
    stop: StopRequest | None = None  # set by `open`: SIGTERM / Ctrl-C requests since before any copy
    lock: LockInfo | None = None  # this process, as the lock file names it

    @property
    def log_path(self) -> Path:
        return self.dir / LOG

    @property
    def start_generation(self) -> int:
        return int(self.payload["state"]["generation"]) if self.payload is not None else 0

    def commit(self) -> None:
        """Call after the written log is closed: a resumed log replaces the old one."""
        checkpoint.fsync(self.write_path)
        if self.write_path != self.log_path:
            os.replace(self.write_path, self.log_path)
            checkpoint.fsync(self.dir)
            (self.dir / RESUME_PREV).unlink(missing_ok=True)  # its records up to the checkpoint are in the new log


@contextmanager
def open(out_dir: Path, config: dict) -> Iterator[Job]:
    """Stop handlers, then the lock, then the resolved state: `with jobdir.open(dir, cfg) as job:`.

    Raises JobLocked (another live process holds the directory; nothing touched), AlreadyComplete,
    CheckpointError, or OSError from the file system (read-only, full, not a directory, ...)."""
    out_dir = Path(out_dir)
    with StopRequest() as stop:
        out_dir.mkdir(parents=True, exist_ok=True)
        with JobLock(out_dir) as lock:
            job = prepare(out_dir, config)
            job.stop, job.lock = stop, lock.info
            yield job


def prepare(out_dir: Path, config: dict) -> Job:
    """Resolve the directory's state (see the module docstring). Call with the lock held."""
    out_dir = Path(out_dir)
    log, ckpt, resume, prev = out_dir / LOG, out_dir / checkpoint.NAME, out_dir / RESUME, out_dir / RESUME_PREV
    notes: list[str] = []
    if log.exists() and is_complete(log):
        diff = config_diff(config, json.loads(read_metadata(log)["config"]))
        if diff:  # not this job's result: an error, not a skip
            raise checkpoint.CheckpointError(
                f"{log} is complete but was made with another config (differs in {', '.join(diff)}); "
                "use another job directory (hydra.sweep.dir / hydra.run.dir) or the config it was made with"
            )
        for spent in (out_dir / CHECKPOINT_TMP, ckpt, prev):  # a commit killed before its clean-up
            spent.unlink(missing_ok=True)
        if resume.exists():
            _aside(resume, notes)
        raise AlreadyComplete(f"{log} is already complete; a run never overwrites a log")
    (out_dir / CHECKPOINT_TMP).unlink(missing_ok=True)  # a checkpoint write that never finished
    if ckpt.exists():
        payload = checkpoint.load(ckpt, config)  # digest, format and config verified, or an error
        needed = int(payload["state"]["generation"])
        held = {p: _generations(p, config) for p in (resume, prev, log)}
        source = next((p for p in (resume, prev, log) if held[p] >= needed), None)
        if source is None:
            notes.append(
                f"{ckpt}: continues from generation {needed}, but no log here holds that many generations; starting afresh"
            )
            for p in (resume, prev, log):
                if p.exists():
                    _aside(p, notes)
            _aside(ckpt, notes, "checkpoint.orphan-{n}.pt")
            return _fresh(out_dir, log, ckpt, notes, config)
        if source == resume:  # a resume that was itself killed after its checkpoint: it becomes the source
            os.replace(resume, prev)
            source = prev
            notes.append(f"{resume} -> {prev} (the source of this resume)")
        elif resume.exists():
            resume.unlink()  # a copy killed before its first checkpoint: all its records are in the source
            notes.append(f"removed {resume}, a partial copy of {source}")
        previous = [source] + [p for p in (log,) if p != source and held[p] >= 0]
        return Job(
            out_dir, resume, ckpt, resume_from=source, payload=payload, previous_logs=previous, notes=_say(notes)
        )
    for stale in (log, resume, prev):
        if stale.exists():
            _aside(stale, notes)
    return _fresh(out_dir, log, ckpt, notes, config)


def _fresh(out_dir: Path, log: Path, ckpt: Path, notes: list[str], config: dict) -> Job:
    moved = [Path(n.split(" -> ")[1]) for n in notes if " -> " in n and n.split(" -> ")[1].endswith(".mcap")]
    previous = [p for p in reversed(moved) if _generations(p, config) >= 0]
    return Job(out_dir, log, ckpt, moved_aside=moved[-1] if moved else None, previous_logs=previous, notes=_say(notes))


def _say(notes: list[str]) -> list[str]:
    for n in notes:
        _log.warning("%s", n)
    return notes


def _generations(path: Path, config: dict) -> int:
    """/generation records before any cut or damage, for a log of this config; -1 otherwise."""
    if not path.exists():
        return -1
    try:
        if config_diff(config, json.loads(read_metadata(path)["config"])):
            return -1
        return scan_log(path).counts.get("/generation", 0)
    except (LogError, KeyError, ValueError):
        return -1


def _aside(path: Path, notes: list[str], pattern: str = "") -> Path:
    if not pattern:
        try:
            damaged = scan_log(path).damaged
        except LogError:
            damaged = False
        pattern = "log.damaged-{n}.mcap" if damaged else "log.incomplete-{n}.mcap"
    n = 1
    while (target := path.with_name(pattern.format(n=n))).exists():
        n += 1
    path.rename(target)
    notes.append(f"{path} -> {target}")
    return target
