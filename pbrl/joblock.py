"""One process per job directory: an exclusive `fcntl.flock` on `<dir>/.pbrl.lock`.

The kernel drops the lock when its holder exits or dies (SIGKILL included), so a crash never
leaves a stale lock; the file itself stays (deleting a lock file races with its next taker). The
holder writes its pid, host and start time into the file, so a second process can name it.

NFS: Linux emulates flock on NFS with POSIX byte-range locks, which the server arbitrates
(NLM for v3, the protocol itself for v4): processes on different clients exclude each other, but
only if the mount has locking (not `nolock`/`local_lock=all`, under which each client locks only
locally). A client that dies holds its lock until the server's lease/grace period ends (90 s by
default on v4).
"""

from __future__ import annotations

import errno
import fcntl
import json
import os
import socket
import time
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path

LOCK_NAME = ".pbrl.lock"


@dataclass(frozen=True)
class LockInfo:
    """Who holds a job directory's lock."""

    pid: int
    host: str
    started: str  # ISO 8601, UTC

    def describe(self) -> str:
        return f"pid {self.pid} on {self.host}, started {self.started}"


class JobLocked(RuntimeError):
    """Another live process holds the job directory."""

    def __init__(self, directory: Path, holder: LockInfo | None):
        self.directory, self.holder = Path(directory), holder
        who = holder.describe() if holder is not None else "another process (it has not written its name yet)"
        super().__init__(f"{directory}: job directory is in use by {who}; nothing was touched")


def _read_info(fd: int) -> LockInfo | None:
    for _ in range(20):  # the holder writes its name right after it takes the lock
        try:
            data = os.pread(fd, 4096, 0)
            d = json.loads(data)
            return LockInfo(int(d["pid"]), str(d["host"]), str(d["started"]))
        except (ValueError, KeyError, TypeError, OSError):
            time.sleep(0.025)
    return None


class JobLock:
    """`with JobLock(dir):` holds the directory or raises JobLocked at once (never waits)."""

    def __init__(self, directory: Path):
        self.directory = Path(directory)
        self.path = self.directory / LOCK_NAME
        self._fd: int | None = None
        self.info: LockInfo | None = None

    def acquire(self) -> "JobLock":
        fd = os.open(self.path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as err:
            if err.errno not in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
                os.close(fd)
                raise
            holder = _read_info(fd)
            os.close(fd)
            raise JobLocked(self.directory, holder) from None
        self.info = LockInfo(os.getpid(), socket.gethostname(), datetime.now(timezone.utc).isoformat(timespec="seconds"))
        data = json.dumps({"pid": self.info.pid, "host": self.info.host, "started": self.info.started}).encode()
        try:
            os.ftruncate(fd, 0)
            os.pwrite(fd, data, 0)
        except OSError:  # a full disk must not stop the lock itself; the name is only for messages
            pass
        self._fd = fd
        return self

    def release(self) -> None:
        if self._fd is not None:
            os.close(self._fd)  # closing the descriptor releases the flock
            self._fd = None

    def __enter__(self) -> "JobLock":
        return self.acquire()

    def __exit__(self, *exc) -> None:
        self.release()


def lock_holder(directory: Path) -> LockInfo | None:
    """Who holds `directory`'s lock, or None when no live process does (or it has no lock file).

    Works from any process, this one included (flock conflicts between open file descriptions)."""
    path = Path(directory) / LOCK_NAME
    try:
        fd = os.open(path, os.O_RDONLY | os.O_CLOEXEC)
    except OSError:
        return None
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
        except OSError as err:
            if err.errno not in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
                return None
            return _read_info(fd) or LockInfo(-1, "?", "?")
        fcntl.flock(fd, fcntl.LOCK_UN)
        return None
    finally:
        os.close(fd)
