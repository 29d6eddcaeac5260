"""What a job directory holds decides what a run does there, before any compute:

- a complete log.mcap: nothing to do (AlreadyComplete); it is never overwritten; one made with
  another config is an error (CheckpointError), not a skip;
- a checkpoint.pt (with its log): resume from it, writing log.resume.mcap, which replaces
  log.mcap only once it is closed; a foreign or corrupt checkpoint is an error;
- an incomplete log.mcap without checkpoint: it is moved aside to log.incomplete-N.mcap
  (never deleted) and the run starts afresh;
- nothing: a fresh run writing log.mcap.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path

from pbrl import checkpoint
from pbrl.log.reader import LogError, is_complete, read_metadata, scan_log

LOG = "log.mcap"
RESUME = "log.resume.mcap"
RESUME_PREV = "log.resume.prev.mcap"


class AlreadyComplete(FileExistsError):
    """The job directory already holds a complete log."""


@dataclass
class Job:
    dir: Path
    write_path: Path  # where this run writes its log
    checkpoint_path: Path
    resume_from: Path | None = None  # the log whose records before the checkpoint are kept
    payload: dict | None = None  # the checkpoint to resume from
    moved_aside: Path | None = None

    @property
    def log_path(self) -> Path:
        return self.dir / LOG

    def commit(self) -> None:
        """Call after the written log is closed: a resumed log replaces the old one."""
        if self.write_path != self.log_path:
            os.replace(self.write_path, self.log_path)
            (self.dir / RESUME_PREV).unlink(missing_ok=True)  # its records up to the checkpoint are in the new log


def prepare(out_dir: Path, config: dict) -> Job:
    out_dir = Path(out_dir)
    log, ckpt = out_dir / LOG, out_dir / checkpoint.NAME
    if log.exists() and is_complete(log):
        diff = checkpoint.config_diff(config, json.loads(read_metadata(log)["config"]))
        if diff:  # not this job's result: an error, not a skip
            raise checkpoint.CheckpointError(
                f"{log} is complete but was made with another config (differs in {', '.join(diff)}); "
                "use another job directory (hydra.sweep.dir / hydra.run.dir) or the config it was made with"
            )
        raise AlreadyComplete(f"{log} is already complete; a run never overwrites a log")
    if ckpt.exists():
        payload = checkpoint.load(ckpt, config)
        needed = int(payload["state"]["generation"])
        source = next((p for p in (out_dir / RESUME, log) if _generations(p) >= needed), None)
        if source is None:
            raise checkpoint.CheckpointError(
                f"{ckpt}: continues from generation {needed}, but no log in {out_dir} holds that many generations"
            )
        if source.name == RESUME:  # a resume that was itself killed: it becomes the source
            source = source.rename(out_dir / RESUME_PREV)
        return Job(out_dir, out_dir / RESUME, ckpt, resume_from=source, payload=payload)
    moved = None
    for stale in (log, out_dir / RESUME):
        if stale.exists():
            moved = _aside(stale)
    return Job(out_dir, log, ckpt, moved_aside=moved)


def _generations(path: Path) -> int:
    if not path.exists():
        return -1
    try:
        return scan_log(path).counts.get("/generation", 0)
    except LogError:
        return -1


def _aside(path: Path) -> Path:
    n = 1
    while (target := path.with_name(f"log.incomplete-{n}.mcap")).exists():
        n += 1
    return path.rename(target)
