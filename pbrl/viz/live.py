"""The live view (`log.live=rerun`): a running run's metrics and each generation's best eval episode,
streamed to a Rerun viewer while it trains, with the entities and blueprint of `analysis.replay`
(`pbrl.viz.viewer`), so the live view and the replay of the finished log look alike.

`log.live_addr` says where to:
    spawn                       start a Rerun viewer on this machine and stream to it (the default)
    rerun+http://HOST:PORT/proxy  a running viewer or server (`rerun --serve-grpc`, or a viewer's address)
    PATH.rrd                    a recording file, written as the run goes (a sink for headless use)

The live view never holds a run up: with `spawn` on a machine without a display (no DISPLAY or
WAYLAND_DISPLAY on Linux) and no viewer already listening on Rerun's port, or with an address where
nothing listens, it says so in one line on stderr and the run goes on without it. `close()` gives a
viewer CLOSE_S seconds to take the last data, on a thread of its own: Rerun's flush and disconnect
block without end on a peer that accepts the connection and never reads (a viewer stuck without a
display), and a blocked main thread would ignore SIGINT and SIGTERM.

Cost: Rerun's Python side takes about 0.2 ms per call, more than a Copy Memory generation can spare,
so the metrics go out in batches every `FLUSH_S` seconds, and a generation's best eval episode is
drawn when the view has used less than `BUDGET` of the process's CPU time so far (always for the
generations of the blueprint's tabs), and the blueprint (55 ms to build and send) is re-sent to bring
the newest tab to the front under the same budget: on a fast task the view skips some episodes
rather than slow the run. CPU time, not wall time, so a machine busy with other jobs does not
loosen the budget.

The view only reads what the loop computed; it draws nothing from the run's random streams and
writes nothing to its log, so a run's log is the same with or without it. The metrics are those of
`analysis.metrics` (mean-of-best-8, the model round's loss and fresh accuracy, training episodes per
preference over the last `viewer.WINDOW` generations) computed on the fly.
"""

from __future__ import annotations

import ctypes
import math
import os
import socket
import sys
import threading
import time
from collections import deque
from urllib.parse import urlsplit

import numpy as np

COUNT = 20  # tabs of eval episodes: about this many generations evenly spaced over the budget, as the replay's `auto`
BUDGET = 0.01  # at most this fraction of the run's CPU time goes into streaming episodes (the tabs' aside)
FLUSH_S = 2.0  # metrics are sent in batches, at most this many seconds apart (each batch costs ~2 ms)
CLOSE_S = 1.0  # what close() waits for a viewer to take the last data: well inside a SIGTERM's grace
PROBE_S = 1.0  # what the start waits for a viewer's port to answer
SPAWN_PORT = 9876  # where rr.spawn starts (or finds) a viewer


def _say(line: str) -> None:
    print(f"live view: {line}", file=sys.stderr, flush=True)


def has_display() -> bool:
    """Whether a viewer window can open here (Linux and other X11/Wayland systems need one of the two)."""
    if sys.platform in ("darwin", "win32"):
        return True
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def endpoint(addr: str) -> tuple[str, int] | None:
    """(host, port) of a gRPC address (rerun+http://HOST:PORT/proxy), None if it names none."""
    try:
        parts = urlsplit(addr)
        port = parts.port or (443 if parts.scheme.endswith("https") else SPAWN_PORT)
    except ValueError:
        return None
    return (parts.hostname, port) if parts.hostname else None


def listening(host: str, port: int, timeout_s: float = PROBE_S) -> bool:
    try:
        with socket.create_connection((host, port), timeout=timeout_s):
            return True
    except OSError:
        return False


def unreachable(addr: str) -> str:
    """Why the live view cannot stream to `addr` ("" when it can try)."""
    if addr.endswith(".rrd"):
        return ""
    if addr == "spawn":
        if has_display() or listening("127.0.0.1", SPAWN_PORT):
            return ""
        return f"no display to open a viewer in and no viewer at 127.0.0.1:{SPAWN_PORT}; the run goes on without it (log.live_addr=PATH.rrd records it instead)"
    where = endpoint(addr)
    if where is None or listening(*where):
        return ""
    return f"nothing listens at {addr}; the run goes on without it"


def tab_generations(generations: int, count: int = COUNT) -> list[int]:
    """About `count` of 0..generations-1 evenly spaced, first and last included (analysis.selection's `auto`)."""
    if generations <= count:
        return list(range(generations))
    return np.unique(np.round(np.linspace(0, generations - 1, count)).astype(int)).tolist()


class LiveView:
    """Streams one run. A listener of its `RunLog` (`log.listeners`): it sees each generation's eval
    episodes, model round and generation record as they are written, nothing else. `close()` at the end.
    `off`: where it could not stream (see the module's docstring); every call is then a no-op."""

    def __init__(
        self,
        addr: str,
        task: str,
        condition: str,
        seed: int,
        generations: int,
        steps: int,
        n_eval: int,
        has_model: bool,
    ):
        why = unreachable(addr)
        self.off = bool(why)
        if self.off:
            _say(why)
            return
        # imported here: a run whose view is off neither loads Rerun nor tears it down at its exit
        import rerun as rr

        from pbrl.viz import viewer

        self.rr, self.viewer = rr, viewer
        self.file_sink = addr.endswith(".rrd")
        self.task = task
        self.series = [e for e in self.viewer.SERIES if has_model or e == "metrics/mean_best8"]
        self.tabs = tab_generations(generations)
        self.args = (task, self.tabs, self.series, "generation", steps, n_eval)
        self.last = generations - 1
        self.rec = rr.RecordingStream(self.viewer.APP_ID, recording_id=self.viewer.recording_id(task, condition, seed))
        bp = self._blueprint(active=self.tabs[0] if self.tabs else None)
        if addr == "spawn":
            self.rec.spawn(default_blueprint=bp)
        elif addr.endswith(".rrd"):
            self.rec.save(addr, default_blueprint=bp)
        else:
            self.rec.connect_grpc(addr, default_blueprint=bp)
        self.rec.send_recording_name(f"{task} / {condition} / seed {seed} (live)")
        self.viewer.series_styles(self.rec, self.series)
        self.history: deque[tuple[int, int]] = deque(
            maxlen=self.viewer.WINDOW + 1
        )  # (episodes, preferences) per generation
        self.pending: dict[str, list[tuple]] = {e: [] for e in self.series}
        self.last_flush = time.perf_counter()
        self.cpu_start = time.process_time()
        self.spent = 0.0  # process CPU seconds inside generation()
        self.drawn = 0
        self.best = None  # (first eval episode index, eval episodes, obs, actions, true return) of this generation
        self.round = {}  # this generation's model round

    # -- RunLog listener ------------------------------------------------------------------------
    def on_eval(
        self,
        generation: int,
        first_index: int,
        n: int,
        obs: np.ndarray,
        actions: np.ndarray,
        true_return: float,
        rewards: np.ndarray | None = None,
    ) -> None:
        self.best = (first_index, n, obs, actions, true_return, rewards)

    def on_model_round(self, fields: dict) -> None:
        self.round = fields

    def on_generation(self, fields: dict) -> None:
        if self.off:
            return
        first, n, obs, actions, ret, rewards = self.best
        self.generation(
            fields["generation"],
            fields["episodes"],
            fields["preferences"],
            first + n - 1,
            fields["mean_best8"],
            self.round.get("loss", math.nan),
            self.round.get("fresh_accuracy", math.nan),
            obs,
            actions,
            first,
            ret,
            rewards,
        )
        self.best, self.round = None, {}

    def _blueprint(self, active):
        task, tabs, series, timeline, steps, n_eval = self.args
        return self.viewer.blueprint(
            task, tabs, series, timeline, steps, n_eval, last_generation=self.last, active=active
        )

    def generation(
        self,
        g: int,
        episodes: int,
        preferences: int,
        last_episode: int,
        mean_best8: float,
        loss: float,
        accuracy: float,
        obs: np.ndarray,
        actions: np.ndarray,
        eval_episode: int,
        eval_return: float,
        rewards: np.ndarray | None = None,
    ) -> None:
        """Generation g's metrics and its best eval episode (obs (T, obs_dim), actions (T, act_dim))."""
        begin, cpu = time.perf_counter(), time.process_time()
        self.history.append((episodes, preferences))
        first_ep, first_pref = self.history[0] if len(self.history) > self.viewer.WINDOW else (0, 0)
        d_pref = preferences - first_pref
        rate = (episodes - first_ep) / d_pref if d_pref > 0 else math.nan
        values = {
            "metrics/mean_best8": mean_best8,
            "metrics/loss": loss,
            "metrics/accuracy": accuracy,
            "metrics/preference_rate": rate,
        }
        for entity in self.series:
            if math.isfinite(values[entity]):
                self.pending[entity].append((g, episodes, last_episode, values[entity]))
        tab = g in self.tabs
        within = self.spent <= BUDGET * (cpu - self.cpu_start)
        if tab or within:
            self.viewer.send_episode(self.rec, self.task, g, 0, obs, actions, eval_episode, eval_return, rewards)
            self.drawn += 1
        if tab and g != self.tabs[0] and (within or g == self.tabs[-1]):
            self.rec.send_blueprint(
                self._blueprint(active=g), make_active=True, make_default=True
            )  # the newest drawn tab in front
        if tab or begin - self.last_flush >= FLUSH_S:
            self._flush()
        self.spent += time.process_time() - cpu

    def _flush(self) -> None:
        for entity, rows in self.pending.items():
            if rows:
                self.viewer.send_scalars(self.rec, entity, *zip(*rows))
                rows.clear()
        self.last_flush = time.perf_counter()

    def close(self, timeout_s: float = CLOSE_S) -> None:
        """Send what is left and disconnect; a viewer that has not taken it within `timeout_s` is left
        behind (a recording file is always finished)."""
        if self.off:
            return
        if self.file_sink:
            self._finish(timeout_s)
            return
        errors: list[BaseException] = []
        finishing = threading.Thread(target=self._finish, args=(timeout_s, errors), name="pbrl-live-close", daemon=True)
        finishing.start()
        finishing.join(timeout_s)
        if finishing.is_alive() or errors:
            self._abandon()
            why = f"within {timeout_s:g} s" if not errors else f"({str(errors[0]).splitlines()[0][:200]})"
            _say(f"the viewer did not take the last data {why}; the run ends without it")

    def _finish(self, timeout_s: float, errors: list | None = None) -> None:
        try:
            self._flush()
            self.rec.flush(timeout_sec=timeout_s)
            self.rec.disconnect()
        except Exception as err:  # the viewer went away or is stuck: the run's own work is unaffected
            if errors is None:
                raise
            errors.append(err)

    def _abandon(self) -> None:
        """Rerun flushes a stream again when it is freed and at exit, which blocks without end on a viewer
        that never reads: this stream is never freed (one object until the process ends), the exit hook dropped."""
        self.rr.unregister_shutdown()
        ctypes.pythonapi.Py_IncRef(ctypes.py_object(self.rec))
