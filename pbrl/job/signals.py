"""Turn SIGTERM (SLURM pre-emption) and Ctrl-C into a request to stop, honoured within a bounded
time anywhere in a generation: the loop checks the request between the generation's phases and
between preference queries (`check`), and the training round runs `interruptible()`, where the
request raises at once. Either way the loop goes back to the generation's start, writes a
checkpoint there and closes its log (`interrupted`). A second signal while the run stops is noted
on stderr and changes nothing: the stop goes on, with no traceback.

SIGUSR2 is caught too, but only where a Python handler for it is already installed (submitit's
requeue handler on SLURM): the run stops the same way, and the caller then calls that handler,
which is restored on exit (pipelines/train.py).
"""

from __future__ import annotations

import os
import signal
import threading
from collections.abc import Iterator
from contextlib import contextmanager


class Stopped(RuntimeError):
    """A stop was requested inside a generation: go back to the generation's boundary."""

    def __init__(self, signal_name: str):
        super().__init__(f"{signal_name} inside a generation")
        self.signal = signal_name


class StopRequest:
    def __init__(self) -> None:
        self.signal: str | None = None  # the first signal's name (SIGTERM, SIGINT, SIGUSR2)
        self.again: list[str] = []  # signals that arrived while the run was already stopping
        self._previous: dict = {}
        self._armed = False

    def __enter__(self) -> StopRequest:
        if threading.current_thread() is threading.main_thread():
            signals = [signal.SIGTERM, signal.SIGINT]
            usr2 = signal.getsignal(signal.SIGUSR2)
            if callable(usr2):  # someone (submitit) wants SIGUSR2: stop cleanly first, then hand it on
                signals.append(signal.SIGUSR2)
            for sig in signals:
                self._previous[sig] = signal.signal(sig, self._handle)
        return self

    def _handle(self, signum, frame) -> None:
        name = signal.Signals(signum).name
        if self.signal is not None:
            self.again.append(name)  # os.write: a print could re-enter a stderr write in progress
            os.write(
                2,
                f"pbrl: {name} again: already stopping after {self.signal} (checkpoint, then the log is closed)\n".encode(),
            )
            return
        self.signal = name
        if self._armed:
            self._armed = False
            raise Stopped(name)

    def check(self) -> None:
        """Raise Stopped if a stop was requested."""
        if self.signal is not None:
            raise Stopped(self.signal)

    @contextmanager
    def interruptible(self) -> Iterator[None]:
        """Inside, a stop request raises Stopped at once (at the main thread's next bytecode): only for
        work whose every effect the loop undoes at the generation's boundary, and that logs nothing."""
        self.check()
        self._armed = True
        try:
            yield
        finally:
            self._armed = False

    def __exit__(self, *exc) -> None:
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)
