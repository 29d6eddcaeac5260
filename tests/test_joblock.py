"""The job lock: one live holder, named; released by the kernel when the holder dies."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys

import pytest

from pbrl.joblock import JobLock, JobLocked, lock_holder

HOLD = "import sys, time; from pbrl.joblock import JobLock; l = JobLock(sys.argv[1]).acquire(); print('held', flush=True); time.sleep(60)"


def test_holder_is_named_and_a_kill_releases_the_lock(tmp_path):
    assert lock_holder(tmp_path) is None  # no lock file yet
    proc = subprocess.Popen([sys.executable, "-c", HOLD, str(tmp_path)], stdout=subprocess.PIPE, text=True)
    try:
        assert proc.stdout.readline().strip() == "held"
        holder = lock_holder(tmp_path)
        assert holder is not None and holder.pid == proc.pid and holder.host == socket.gethostname()
        with pytest.raises(JobLocked, match=rf"{tmp_path}: job directory is in use by pid {proc.pid} on .*, started 20"):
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
