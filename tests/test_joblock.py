"""The job lock: one live holder, named; released by the kernel when the holder dies."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time

import pytest

from pbrl.job.lock import LOCK_NAME, JobLock, JobLocked, LockFileRefused, lock_holder, remove_unheld

HOLD = "import sys, time; from pbrl.job.lock import JobLock; l = JobLock(sys.argv[1]).acquire(); print('held', flush=True); time.sleep(60)"


def test_holder_is_named_and_a_kill_releases_the_lock(tmp_path):
    assert lock_holder(tmp_path) is None  # no lock file yet
    proc = subprocess.Popen([sys.executable, "-c", HOLD, str(tmp_path)], stdout=subprocess.PIPE, text=True)
    try:
        assert proc.stdout.readline().strip() == "held"
        holder = lock_holder(tmp_path)
        assert holder is not None and holder.pid == proc.pid and holder.host == socket.gethostname()
        with pytest.raises(
            JobLocked, match=rf"{tmp_path}: job directory is in use by pid {proc.pid} on .*, started 20"
        ):
            JobLock(tmp_path).acquire()
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    assert lock_holder(tmp_path) is None  # the kernel dropped it: no stale lock
    with JobLock(tmp_path) as lock:
        assert lock.info.pid == os.getpid()
        assert lock_holder(tmp_path).pid == os.getpid()  # seen from this process too
        with pytest.raises(JobLocked):
            JobLock(tmp_path).acquire()  # a second descriptor of the same process is refused as well
    assert lock_holder(tmp_path) is None


# --- what a lock file may be: planted files are refused, never written ---------------------------


def _planted(tmp_path, kind: str):
    """A `.pbrl.lock` planted by someone else: (the path, what must stay as it was)."""
    lock = tmp_path / "job" / ".pbrl.lock"
    lock.parent.mkdir()
    target = tmp_path / "precious.txt"
    target.write_text("keep me")
    if kind == "symlink":
        lock.symlink_to(target)
    elif kind == "dangling symlink":
        lock.symlink_to(tmp_path / "nowhere")
    elif kind == "hard link":
        os.link(target, lock)
    elif kind == "fifo":
        os.mkfifo(lock)
    elif kind == "directory":
        lock.mkdir()
    elif kind == "foreign file":
        lock.write_text("not a lock: someone's notes")
    return lock, target


@pytest.mark.parametrize(
    "kind,why",
    [
        ("symlink", "a symbolic link"),
        ("dangling symlink", "a symbolic link"),
        ("hard link", "a file with 2 hard links"),
        ("fifo", "not a regular file"),
        ("directory", "a directory"),
        ("foreign file", "holds no lock record"),
    ],
)
def test_a_planted_lock_file_is_refused_and_left_as_it_was(tmp_path, kind, why):
    lock, target = _planted(tmp_path, kind)
    before = os.lstat(lock)
    with pytest.raises(LockFileRefused) as refused:
        JobLock(lock.parent).acquire()
    message = str(refused.value)
    assert message.startswith(f"{lock}: ") and why in message and "\n" not in message
    assert target.read_text() == "keep me" and not (tmp_path / "nowhere").exists()  # never followed, never truncated
    after = os.lstat(lock)
    assert (after.st_mode, after.st_ino, after.st_size, after.st_mtime_ns) == (
        before.st_mode,
        before.st_ino,
        before.st_size,
        before.st_mtime_ns,
    )
    if kind == "foreign file":
        assert lock.read_text() == "not a lock: someone's notes"
    assert lock_holder(lock.parent) is None  # analysis: no holder, and no hang on the FIFO


def test_an_empty_lock_file_or_an_old_record_is_taken(tmp_path):
    """What pbrl itself leaves: an empty file (killed before it wrote its name) or a previous holder's record."""
    (tmp_path / ".pbrl.lock").write_text("")
    with JobLock(tmp_path):
        assert lock_holder(tmp_path).pid == os.getpid()
    with JobLock(tmp_path):  # the file now holds this process's old record
        pass


STALE = (
    "import json, os, sys, time; from pbrl.job.lock import JobLock; l = JobLock(sys.argv[1]).acquire(); "
    "os.pwrite(l._fd, json.dumps({'pid': int(sys.argv[2]), 'host': sys.argv[3], 'started': '2020-01-01T00:00:00+00:00'}).encode().ljust(80), 0); "
    "print('held', flush=True); time.sleep(60)"
)


@pytest.mark.slow
def test_a_lock_held_under_a_dead_holders_name_is_named_stale(tmp_path):
    """The lock is held, but the file names a process that has exited (a child that inherited the
    descriptor still holds it, say): the message says stale and names the dead pid and host."""
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    host = socket.gethostname()
    proc = subprocess.Popen(
        [sys.executable, "-c", STALE, str(tmp_path), str(dead.pid), host], stdout=subprocess.PIPE, text=True
    )
    try:
        assert proc.stdout.readline().strip() == "held"
        with pytest.raises(JobLocked) as locked:
            JobLock(tmp_path).acquire()
        message = str(locked.value)
        assert f"pid {dead.pid} on {host}" in message and "stale" in message and "has exited" in message
        holder = lock_holder(tmp_path)
        assert holder.stale and holder.pid == dead.pid
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait()


# --- probes (`report`, `runs`: lock_holder) never make a starting run refuse ---------------------

PROBE = """
import os, sys
from pbrl.job.lock import lock_holder
folder, stop, seen = sys.argv[1], sys.argv[2], sys.argv[3]
probes = 0
print("probing", flush=True)
while not os.path.exists(stop):
    lock_holder(folder)
    probes += 1
    if probes % 50 == 0:
        with open(seen, "w") as f:
            f.write(str(probes))
print(probes, flush=True)
"""
STARTS = 3000
PROBES = 100  # each probe's at the least, while the starts go on (on 2 cores one may start late)


@pytest.mark.slow
def test_a_tight_loop_of_probes_never_makes_a_starting_run_refuse(tmp_path):
    JobLock(tmp_path).acquire().release()  # the lock file exists, as in a resumed job's directory
    stop, seen = tmp_path / "stop", [tmp_path / f"seen{i}" for i in range(2)]
    probes = [
        subprocess.Popen(
            [sys.executable, "-c", PROBE, str(tmp_path), str(stop), str(seen[i])], stdout=subprocess.PIPE, text=True
        )
        for i in range(2)
    ]

    def probed() -> int:
        return min(int(f.read_text() or 0) if f.exists() else 0 for f in seen)

    starts = refused = 0
    deadline = time.monotonic() + 120
    try:
        assert all(p.stdout.readline().strip() == "probing" for p in probes)
        while (starts < STARTS or probed() < PROBES) and time.monotonic() < deadline:
            try:
                JobLock(tmp_path).acquire().release()
            except JobLocked:
                refused += 1
            starts += 1
    finally:
        stop.touch()
        counts = [int(p.communicate(timeout=30)[0].strip() or 0) for p in probes]
    assert min(counts) >= PROBES  # the probes ran alongside the starts
    assert refused == 0, f"{refused} of {starts} starts refused while {sum(counts)} probes ran"


def test_a_refusal_never_removes_a_held_lock_file(tmp_path):
    """The race CI met: two runs start in a folder Hydra made for each; the refused one must leave
    the holder's lock file, or a third run could make a new one and run beside the holder."""
    proc = subprocess.Popen([sys.executable, "-c", HOLD, str(tmp_path)], stdout=subprocess.PIPE, text=True)
    try:
        assert proc.stdout.readline().strip() == "held"
        assert remove_unheld(tmp_path) is False and (tmp_path / LOCK_NAME).exists()
        with pytest.raises(JobLocked):
            JobLock(tmp_path).acquire()  # a third run is still refused
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    assert remove_unheld(tmp_path) is True and not (tmp_path / LOCK_NAME).exists()
    assert remove_unheld(tmp_path) is False  # nothing there


def test_a_lock_on_a_file_removed_meanwhile_is_taken_again_on_the_new_file(tmp_path, monkeypatch):
    """A run that opened the lock file just before a refused run removed it must not hold a lock on
    the unlinked file: it opens the path again, so two runs can never hold two different files."""
    from pbrl.job import lock as lock_module

    real, calls = lock_module.fcntl.flock, []

    def flock(fd, op):
        if not calls:  # the first lock taken: the file is removed right then, as remove_unheld would
            (tmp_path / LOCK_NAME).unlink()
        calls.append(op)
        return real(fd, op)

    monkeypatch.setattr(lock_module.fcntl, "flock", flock)
    with JobLock(tmp_path) as held:
        assert len(calls) == 2  # taken, found unlinked, taken again on the new file
        at, mine = os.stat(tmp_path / LOCK_NAME), os.fstat(held._fd)
        assert (at.st_dev, at.st_ino) == (mine.st_dev, mine.st_ino)
        assert lock_holder(tmp_path).pid == os.getpid()
