"""One process per job directory: an exclusive lock on `<dir>/.pbrl.lock`, both an `fcntl.flock`
and an open-file-description (OFD) write lock on the whole file, taken on one descriptor.

The kernel drops the lock when its holder exits or dies (SIGKILL included), so a crash never
leaves a stale lock; the file itself stays. The one exception is a refused run's own file in a
folder Hydra made for it alone (`remove_unheld`): it is unlinked only while held by the remover,
and a taker checks after locking that its file is still the one at the path (else it opens the
path again), so a held file is never removed and two runs never lock two different files. The
holder writes its pid, host and start time into the file, so a second process can name it.

A probe (`lock_holder`: `analysis.report`, `runs`) takes no lock: it asks the kernel whether the OFD
lock could be placed (F_OFD_GETLK), so probes never make a starting run refuse. A probe that took a
shared flock, as before, did: the starting run's exclusive one failed in that instant. The flock is
kept so that a run of an older pbrl (flock only) and a newer one still exclude each other; a probe
of this version does not see a run of an older one. Where the platform has no OFD locks (not Linux),
the lock is the flock alone and the probe takes a shared flock, as before.

The file is opened without following links (O_NOFOLLOW) and must be a regular file with one link
that is empty or holds a lock record: a symlink, a FIFO, a hard link or any other file planted
there is refused (LockFileRefused), never truncated or written. A name whose process has exited
while the lock is still held (a child that inherited the descriptor, or a new holder that has not
written its name yet) is reported as stale.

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
import stat
import struct
import time
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path

LOCK_NAME = ".pbrl.lock"
_OFD = hasattr(fcntl, "F_OFD_SETLK")
_FLOCK = struct.Struct("hhqqi4x")  # struct flock on Linux: l_type, l_whence, l_start, l_len, l_pid (+ padding)
_BUSY = (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES)


@dataclass(frozen=True)
class LockInfo:
    """Who holds a job directory's lock."""

    pid: int
    host: str
    started: str  # ISO 8601, UTC
    stale: bool = False  # the named process has exited (checked on this host only)

    def describe(self) -> str:
        name = f"pid {self.pid} on {self.host}, started {self.started}"
        if self.stale:
            return f"a process the lock file does not name: it names {name}, which has exited (a stale name; the lock may be held by a process it started)"
        return name


class LockError(RuntimeError):
    """The job directory cannot be locked; the message is one line naming the lock file or its holder."""


class JobLocked(LockError):
    """Another live process holds the job directory."""

    def __init__(self, directory: Path, holder: LockInfo | None):
        self.directory, self.holder = Path(directory), holder
        who = holder.describe() if holder is not None else "another process (it has not written its name yet)"
        super().__init__(f"{directory}: job directory is in use by {who}; nothing was touched")


class LockFileRefused(LockError):
    """What is at `<dir>/.pbrl.lock` is not a lock file pbrl may use."""

    def __init__(self, path: Path, why: str):
        self.path = Path(path)
        super().__init__(f"{path}: {why}, not a pbrl lock file; nothing was touched (remove it if it is yours)")


def _parse(data: bytes) -> LockInfo | None:
    try:
        d = json.loads(data)
        return LockInfo(int(d["pid"]), str(d["host"]), str(d["started"]))
    except (ValueError, KeyError, TypeError):
        return None


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's live process
        return True
    return True


def _read_info(fd: int) -> LockInfo | None:
    """The holder's name; a name whose process has exited on this host is marked stale."""
    info = None
    for _ in range(20):  # the holder writes its name right after it takes the lock
        try:
            info = _parse(os.pread(fd, 4096, 0))
        except OSError:
            info = None
        if info is not None and (info.host != socket.gethostname() or _alive(info.pid)):
            return info
        time.sleep(0.025)
    return LockInfo(info.pid, info.host, info.started, stale=True) if info is not None else None


def _open_lock_file(path: Path, flags: int) -> tuple[int, bool]:
    """(descriptor, created) for the lock file; LockFileRefused for anything but a pbrl lock file."""
    flags |= os.O_CLOEXEC | os.O_NOFOLLOW | os.O_NONBLOCK  # a FIFO must not block the open
    created = False
    try:
        if flags & os.O_RDWR:
            try:
                fd, created = os.open(path, flags | os.O_CREAT | os.O_EXCL, 0o644), True
            except FileExistsError:
                fd = os.open(path, flags)
        else:
            fd = os.open(path, flags)
    except OSError as err:
        if err.errno == errno.ELOOP:
            raise LockFileRefused(path, "a symbolic link") from None
        if err.errno == errno.EISDIR:
            raise LockFileRefused(path, "a directory") from None
        raise
    info = os.fstat(fd)
    why = ""
    if not stat.S_ISREG(info.st_mode):
        why = "not a regular file"
    elif info.st_nlink != 1:
        why = f"a file with {info.st_nlink} hard links"
    elif not created and info.st_size and _parse(os.pread(fd, 4096, 0)) is None:
        why = f"a file of {info.st_size} bytes that holds no lock record"
    if why:
        os.close(fd)
        raise LockFileRefused(path, why)
    return fd, created


class JobLock:
    """`with JobLock(dir):` holds the directory or raises JobLocked at once (never waits)."""

    def __init__(self, directory: Path):
        self.directory = Path(directory)
        self.path = self.directory / LOCK_NAME
        self._fd: int | None = None
        self.info: LockInfo | None = None

    def acquire(self) -> JobLock:
        for _ in range(100):  # a lock file removed between our open and our lock (remove_unheld): open again
            fd = self._lock()
            if fd is not None and _is_at(fd, self.path):
                break
            if fd is not None:
                os.close(fd)
        else:
            raise LockError(f"{self.path}: the lock file kept being replaced while it was taken; nothing was touched")
        self.info = LockInfo(
            os.getpid(), socket.gethostname(), datetime.now(timezone.utc).isoformat(timespec="seconds")
        )
        data = json.dumps({"pid": self.info.pid, "host": self.info.host, "started": self.info.started}).encode()
        try:
            os.ftruncate(fd, 0)
            os.pwrite(fd, data, 0)
        except OSError:  # a full disk must not stop the lock itself; the name is only for messages
            pass
        self._fd = fd
        return self

    def _lock(self) -> int | None:
        """The lock file's descriptor with both locks taken; JobLocked when another process holds them;
        None when the file was removed meanwhile (its remover held it: try the path again)."""
        fd, _ = _open_lock_file(self.path, os.O_RDWR)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            if _OFD:
                fcntl.fcntl(fd, fcntl.F_OFD_SETLK, _whole_file(fcntl.F_WRLCK))
        except OSError as err:
            if err.errno not in _BUSY:
                os.close(fd)
                raise
            gone = not _is_at(fd, self.path)
            holder = None if gone else _read_info(fd)
            os.close(fd)
            if gone:
                time.sleep(0.001)
                return None
            raise JobLocked(self.directory, holder) from None
        return fd

    def release(self) -> None:
        if self._fd is not None:
            os.close(self._fd)  # closing the descriptor releases both locks
            self._fd = None

    def __enter__(self) -> JobLock:
        return self.acquire()

    def __exit__(self, *exc) -> None:
        self.release()


def _is_at(fd: int, path: Path) -> bool:
    """The open file is the one at `path` now (not one that was unlinked or replaced meanwhile)."""
    try:
        at = os.stat(path, follow_symlinks=False)
    except FileNotFoundError:
        return False
    held = os.fstat(fd)
    return (at.st_dev, at.st_ino) == (held.st_dev, held.st_ino)


def remove_unheld(directory: Path) -> bool:
    """Remove `directory`'s lock file where no process holds it (a refused run's own); whether it did.

    The lock is taken first and the file unlinked while held, so a holder's file is never removed,
    and a process that opened the file meanwhile finds it gone once it has the lock (`JobLock.acquire`
    checks that its file is still the one at the path) and makes a new one."""
    path = Path(directory) / LOCK_NAME
    if not path.is_file():
        return False
    lock = JobLock(directory)
    try:
        lock.acquire()
    except (LockError, OSError):
        return False
    try:
        path.unlink(missing_ok=True)
    finally:
        lock.release()
    return True


def _whole_file(kind: int) -> bytes:
    return _FLOCK.pack(kind, os.SEEK_SET, 0, 0, 0)


def _held(fd: int) -> bool:
    """Whether a live process holds the lock, asked without taking any (OFD), or with a shared flock
    released at once where there are no OFD locks."""
    if _OFD:
        kind = _FLOCK.unpack(fcntl.fcntl(fd, fcntl.F_OFD_GETLK, _whole_file(fcntl.F_WRLCK)))[0]
        return kind != fcntl.F_UNLCK
    try:
        fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
    except OSError as err:
        if err.errno not in _BUSY:
            raise
        return True
    fcntl.flock(fd, fcntl.LOCK_UN)
    return False


def lock_holder(directory: Path) -> LockInfo | None:
    """Who holds `directory`'s lock, or None when no live process does (or it has no lock file).

    Works from any process, this one included (both locks conflict between open file descriptions);
    takes no lock that a starting run could run into (on Linux)."""
    path = Path(directory) / LOCK_NAME
    try:
        fd, _ = _open_lock_file(path, os.O_RDONLY)
    except (OSError, LockFileRefused):
        return None
    try:
        if not _held(fd):
            return None
        return _read_info(fd) or LockInfo(-1, "unknown host", "at an unknown time")
    except OSError:
        return None
    finally:
        os.close(fd)
