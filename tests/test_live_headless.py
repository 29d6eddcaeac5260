"""log.live=rerun never holds a run up (issue 28): real `python -m pipelines.train` processes with no
display (DISPLAY and WAYLAND_DISPLAY unset, Rerun's viewer on PATH as in an install).

- with no viewer anywhere, the run says so in one line, finishes, and its log is complete;
- a SIGTERM or SIGINT while it trains is honoured within 3 s (the log closed `interrupted`; exit 143 / 130);
- a viewer that accepts the connection and never reads (one stuck without a display) costs the run
  at most live.CLOSE_S at its end (its close), with one line saying so; the process exits.
"""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
from helpers import messages

ROOT = Path(__file__).resolve().parents[1]
SHORT = ["task=copy_memory", "budget.episodes=96"]  # 3 generations
LONG = ["task=copy_memory", "budget.episodes=2000000"]  # far longer than the test waits
RERUN_PORT = 9876  # where `rr.spawn` starts or finds a viewer
STOP_S = 3.0  # from the signal to the log closed `interrupted`
EXIT_S = 15.0  # to the exit: the interpreter's teardown alone takes 2-4 s on a busy 2-core machine


def _env() -> dict:
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    env["PATH"] = f"{Path(sys.executable).parent}{os.pathsep}{env.get('PATH', '')}"  # `rerun`, as installed
    env["PYTHONPATH"] = f"{ROOT}{os.pathsep}{env.get('PYTHONPATH', '')}"
    return env


def _train(job: Path, args: list[str]) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "pipelines.train", *args, "log.live=rerun", f"hydra.run.dir={job}"],
        cwd=ROOT,
        env=_env(),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def _finish(proc: subprocess.Popen, timeout_s: float) -> tuple[int, list[str]]:
    try:
        _, err = proc.communicate(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        proc.kill()
        _, err = proc.communicate()
        pytest.fail(f"still running after {timeout_s} s; stderr: {err[-2000:]}")
    return proc.returncode, err.splitlines()


@pytest.fixture
def no_viewer():
    try:
        socket.create_connection(("127.0.0.1", RERUN_PORT), timeout=0.2).close()
    except OSError:
        return
    pytest.skip(f"something listens on 127.0.0.1:{RERUN_PORT} (a Rerun viewer?): the no-viewer case cannot be made")


def _live_lines(lines: list[str]) -> list[str]:
    return [line for line in lines if line.startswith("live view:")]


@pytest.mark.slow
def test_no_display_and_no_viewer_is_one_line_and_the_run_finishes(tmp_path, no_viewer):
    code, lines = _finish(_train(tmp_path / "job", SHORT), 120)
    assert code == 0, "\n".join(lines[-30:])
    assert _live_lines(lines) == [
        f"live view: no display to open a viewer in and no viewer at 127.0.0.1:{RERUN_PORT}; "
        "the run goes on without it (log.live_addr=PATH.rrd records it instead)"
    ]
    assert not [line for line in lines if "rerun" in line.lower() or "grpc" in line.lower()]
    scan, _ = messages(tmp_path / "job" / "log.mcap")
    assert scan.complete


def _end(log: Path) -> dict | None:
    """The log's pbrl_end record once it is closed, else None."""
    try:
        scan, _ = messages(log)
    except Exception:  # still being written
        return None
    return scan.metadata["pbrl_end"] if scan.complete else None


@pytest.mark.slow
@pytest.mark.parametrize("sig, code, name", [(signal.SIGTERM, 143, "SIGTERM"), (signal.SIGINT, 130, "SIGINT")])
def test_a_stop_signal_is_honoured_within_3_s(tmp_path, no_viewer, sig, code, name):
    log = tmp_path / "job" / "log.mcap"
    proc = _train(tmp_path / "job", LONG)
    deadline = time.monotonic() + 120
    while not log.exists():  # training has begun (the stop handlers are in place)
        assert proc.poll() is None and time.monotonic() < deadline, proc.communicate()[1][-2000:]
        time.sleep(0.1)
    time.sleep(1.0)
    proc.send_signal(sig)
    sent = time.monotonic()
    while (end := _end(log)) is None and time.monotonic() - sent < STOP_S:
        time.sleep(0.05)
    closed = time.monotonic() - sent
    got, lines = _finish(proc, EXIT_S)
    assert got == code, "\n".join(lines[-30:])
    assert end is not None, f"the log was not closed {STOP_S} s after {name}"
    assert (end["status"], end["reason"]) == ("interrupted", name), f"closed after {closed:.1f} s"
    assert len(_live_lines(lines)) == 1


class StuckViewer:
    """A TCP port that accepts connections and never reads or answers."""

    def __init__(self):
        self.sock = socket.create_server(("127.0.0.1", 0))
        self.port = self.sock.getsockname()[1]
        self.conns: list[socket.socket] = []
        threading.Thread(target=self._accept, daemon=True).start()

    def _accept(self):
        while True:
            try:
                self.conns.append(self.sock.accept()[0])
            except OSError:
                return

    def close(self):
        self.sock.close()
        for c in self.conns:
            c.close()


@pytest.mark.slow
def test_a_viewer_that_never_reads_does_not_hold_the_exit_up(tmp_path):
    viewer = StuckViewer()
    try:
        addr = f"rerun+http://127.0.0.1:{viewer.port}/proxy"
        code, lines = _finish(_train(tmp_path / "job", SHORT + [f"log.live_addr={addr}"]), 120)
        assert viewer.conns  # it did connect
    finally:
        viewer.close()
    assert code == 0, "\n".join(lines[-30:])
    (line,) = _live_lines(lines)  # timed out, or Rerun's flush gave up at the same moment
    assert line.startswith("live view: the viewer did not take the last data ") and line.endswith(
        "; the run ends without it"
    )
    assert messages(tmp_path / "job" / "log.mcap")[0].complete


@pytest.mark.slow
def test_an_address_where_nothing_listens_is_one_line(tmp_path):
    with socket.create_server(("127.0.0.1", 0)) as s:
        port = s.getsockname()[1]  # free once closed
    addr = f"rerun+http://127.0.0.1:{port}/proxy"
    code, lines = _finish(_train(tmp_path / "job", SHORT + [f"log.live_addr={addr}"]), 120)
    assert code == 0, "\n".join(lines[-30:])
    assert _live_lines(lines) == [f"live view: nothing listens at {addr}; the run goes on without it"]
