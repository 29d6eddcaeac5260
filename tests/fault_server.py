"""A fork server for the fault-injection tests: imports the pipeline once, then forks one real
`python -m pipelines.train ...` process per request (milliseconds instead of seconds of start-up),
optionally with a fault planted at an exact point of the run.

Protocol (one JSON object per line on stdin / stdout):
    {"run": [hydra overrides], "out": "file for the child's stdout+stderr", "plan": {...}}  -> {"pid": N}
    {"wait": N, "timeout": s}                                                             -> {"code": c}
c is the exit code, or -signal for a child killed by a signal, or null on timeout.

Plans (the fault is a signal the child sends itself at that point; `signal`: KILL or TERM):
    {"at": "copy", "after": k}        after the k-th message read from the old log during the resume's copy
    {"at": "checkpoint", "nth": n, "when": "mid" | "after"}
                                      in the n-th checkpoint write: half of checkpoint.pt.tmp written / just renamed
    {"at": "commit", "when": "before" | "between"}
                                      at the final rename: before it / after it, before the clean-up
    {"at": "lock"}                    right after taking the job lock, before the directory is read
    {"at": "slow", "sleep": s}        no signal: each checkpoint write waits s seconds (a longer run)
    {"at": "train_step", "nth": n}    inside the n-th training step of the run (a minibatch drawn)
    {"at": "answer", "nth": n}        as the synthetic teacher answers the run's n-th query
`signal` may also be INT or USR2. "also": [plans] plants more faults in the same run (a second signal).
"usr2_marker": PATH installs a SIGUSR2 handler before the run, as submitit does: it writes the log's
end status (or "open") to PATH and exits with code 7.
"""

from __future__ import annotations

import json
import os
import resource
import signal
import subprocess
import sys
import traceback
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

import pipelines.train
from pbrl.job import checkpoint
from pbrl.job import directory as jobdir
from pbrl.job import lock as joblock
from pbrl.log import writer


def _fire(plan: dict) -> None:
    os.kill(os.getpid(), getattr(signal, "SIG" + plan.get("signal", "KILL")))


def _nth_call(owner, name: str, plan: dict) -> None:
    """Fire `plan` inside the n-th call of owner.name (before it returns)."""
    original, calls = getattr(owner, name), [0]

    def wrapped(*args, **kwargs):
        calls[0] += 1
        if calls[0] == plan["nth"]:
            _fire(plan)
        return original(*args, **kwargs)

    setattr(owner, name, wrapped)


def _usr2_marker(path: str) -> None:
    def handler(signum, frame):
        from pbrl.log.reader import scan_log

        job = Path(sys.argv[-1].split("=", 1)[1])
        try:
            status = scan_log(job / "log.mcap").metadata.get("pbrl_end", {}).get("status", "open")
        except Exception as err:
            status = f"unreadable: {err}"
        Path(path).write_text(status)
        sys.exit(7)

    signal.signal(signal.SIGUSR2, handler)


def _plant(plan: dict) -> None:
    for extra in plan.get("also", []):
        _plant(extra)
    at = plan.get("at")
    if at == "train_step":
        from pbrl.models.buffer import PreferenceBuffer

        _nth_call(PreferenceBuffer, "sample_with_lengths", plan)
    elif at == "answer":
        from pbrl.feedback.teacher import SyntheticTeacher

        _nth_call(SyntheticTeacher, "answer", plan)
    elif at == "copy":
        original = writer.iter_log

        def iter_log(*args, **kwargs):
            for i, item in enumerate(original(*args, **kwargs)):
                if i == plan["after"]:
                    _fire(plan)
                yield item

        writer.iter_log = iter_log
    elif at == "checkpoint":
        original_write = checkpoint.write_atomic
        calls = [0]

        def write_atomic(path, payload):
            calls[0] += 1
            if calls[0] != plan["nth"]:
                return original_write(path, payload)
            if plan["when"] == "mid":
                tmp = path.with_name(path.name + ".tmp")
                tmp.write_bytes(checkpoint.MAGIC + b" half-written")
                _fire(plan)
                return original_write(path, payload)
            original_write(path, payload)
            _fire(plan)

        checkpoint.write_atomic = write_atomic
    elif at == "commit":
        original_commit = jobdir.Job.commit

        def commit(self):
            if plan["when"] == "before":
                _fire(plan)
                return original_commit(self)
            if self.write_path == self.log_path:  # a fresh run: after it, before the checkpoint is removed
                original_commit(self)
                return _fire(plan)
            os.replace(self.write_path, self.log_path)
            _fire(plan)  # between the rename and the clean-up
            return original_commit(self) if self.write_path.exists() else None

        jobdir.Job.commit = commit
    elif at == "slow":  # a longer run: every checkpoint write waits `sleep` seconds first
        original_slow = checkpoint.write_atomic

        def slow_write(path, payload):
            import time

            time.sleep(plan["sleep"])
            return original_slow(path, payload)

        checkpoint.write_atomic = slow_write
    elif at == "lock":
        original_acquire = joblock.JobLock.acquire

        def acquire(self):
            out = original_acquire(self)
            _fire(plan)
            return out

        joblock.JobLock.acquire = acquire


def _child(request: dict) -> None:
    fd = os.open(request["out"], os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
    os.dup2(fd, 1)
    os.dup2(fd, 2)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    signal.signal(signal.SIGINT, signal.SIG_DFL)
    code = 1
    try:
        plan = request.get("plan") or {}
        if "fsize" in plan:  # a file-size limit (RLIMIT_FSIZE): writes beyond it fail with EFBIG
            resource.setrlimit(resource.RLIMIT_FSIZE, (plan["fsize"], plan["fsize"]))
        _plant(plan)
        if "usr2_marker" in plan:
            _usr2_marker(plan["usr2_marker"])
        # As `python -m pipelines.train` runs it: Hydra finds conf/ relative to the __main__ file.
        sys.argv = [os.path.join(ROOT, "pipelines", "train.py"), *request["run"]]
        sys.modules["__main__"].__file__ = sys.argv[0]
        pipelines.train.main.__wrapped__.__module__ = "__main__"
        pipelines.train.main()
        code = 0
    except SystemExit as err:
        code = err.code if isinstance(err.code, int) else (0 if err.code is None else 1)
    except BaseException:
        traceback.print_exc()
    finally:
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(code)


def _wait(pid: int, timeout: float) -> int | None:
    import time

    deadline = time.monotonic() + timeout
    while True:
        done, status = os.waitpid(pid, os.WNOHANG)
        if done:
            return os.waitstatus_to_exitcode(status)
        if time.monotonic() > deadline:
            return None
        time.sleep(0.005)


class Client:
    """The test's side: start the server, fork runs of `args` + overrides, wait for them."""

    def __init__(self, args: list[str]) -> None:
        self.args = list(args)
        self.proc = subprocess.Popen(
            [sys.executable, os.path.abspath(__file__)],
            cwd=ROOT,
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            text=True,
            bufsize=1,
        )

    def _ask(self, request: dict) -> dict:
        self.proc.stdin.write(json.dumps(request) + "\n")
        self.proc.stdin.flush()
        line = self.proc.stdout.readline()
        assert line, "fault server died"
        return json.loads(line)

    def start(self, job: Path, out: Path, plan: dict | None = None, extra: tuple[str, ...] = ()) -> int:
        return self._ask({"run": [*self.args, *extra, f"hydra.run.dir={job}"], "out": str(out), "plan": plan or {}})[
            "pid"
        ]

    def wait(self, pid: int, timeout: float = 120) -> int:
        code = self._ask({"wait": pid, "timeout": timeout})["code"]
        assert code is not None, f"run {pid} did not end within {timeout} s"
        return code

    def close(self) -> None:
        self.proc.stdin.close()
        try:
            self.proc.wait(timeout=60)
        except subprocess.TimeoutExpired:  # a loaded machine: the server's own exit is not under test
            self.proc.kill()
            self.proc.wait(timeout=60)


@contextmanager
def serving(args: list[str]) -> Iterator[Client]:
    """A fork server for runs of `args` (a module fixture: `with serving(ARGS) as s: yield s`)."""
    server = Client(args)
    try:
        yield server
    finally:
        server.close()


def reference_run(server: Client, folder: Path, timeout: float = 120) -> Path:
    """Run `server`'s args, never interrupted, into folder/job; its log."""
    assert server.wait(server.start(folder / "job", folder / "out.txt"), timeout) == 0, (folder / "out.txt").read_text()
    return folder / "job" / "log.mcap"


def _warm_up() -> None:
    """One tiny run in this process first, so that every forked child starts warm (the first run in
    a process spends about a second on one-time initialisation; a 20-generation run then takes 0.3 s)."""
    import tempfile

    from helpers import compose_run

    from pbrl.loop import run

    with tempfile.TemporaryDirectory() as d:
        run(compose_run(["budget.episodes=64", "checkpoint.every=1"]), Path(d) / "warm")


def main() -> None:
    _warm_up()
    for line in sys.stdin:
        request = json.loads(line)
        if "run" in request:
            pid = os.fork()
            if pid == 0:
                _child(request)
            reply = {"pid": pid}
        else:
            reply = {"code": _wait(request["wait"], request.get("timeout", 120))}
        sys.stdout.write(json.dumps(reply) + "\n")
        sys.stdout.flush()


if __name__ == "__main__":
    main()
