"""The labelling session between one asking thread (the training loop or `analysis.label`) and the
page's HTTP handlers: at most one pending query, the first valid answer to it wins.

Thread-safe, no server code: the asking thread calls `post` then `wait`; the server's handlers call
`state` and `submit`. `version` grows whenever what the page shows changes (a new query, an answer,
the end), so a page long-polls `state(since=version)` and redraws when it changes.
"""

from __future__ import annotations

import itertools
import math
import threading
import time
from dataclasses import dataclass
from typing import Callable

LABELS = ("first", "second", "tie", "skip")


class Conflict(Exception):
    """An answer to a query that is not pending (stale, or already answered): HTTP 409."""


class Invalid(Exception):
    """A malformed answer: HTTP 422."""


@dataclass
class Reply:
    """What a person answered to one query."""

    label: str  # first | second | tie | skip
    response_s: float  # seconds from the query first reaching a page to the answer
    labeler: str


class Session:
    def __init__(self, question: str, task: str, default_labeler: str = ""):
        self.question = question
        self.task = task
        self.default_labeler = default_labeler
        self._lock = threading.Lock()
        self._answered = threading.Condition(self._lock)
        self._ids = itertools.count(1)
        self._pending: dict | None = None  # the query on screen: id, payload
        self._shown_at: float | None = None
        self._reply: Reply | None = None
        self._last_id = 0
        self.version = 0
        self.done = False
        self.message = ""
        self.answered = 0  # answers given by a person in this session (replayed or timed-out ones not counted)
        self._response_total = 0.0
        self.progress: dict = {}
        self.on_change: Callable[[], None] = lambda: None  # set by the server: wakes its long polls

    # --- the asking thread -------------------------------------------------------------------
    def post(self, payload: dict, progress: dict | None = None) -> int:
        """Show a query (payload: what the page draws); returns its id."""
        with self._lock:
            qid = next(self._ids)
            self._pending = {"id": qid, **payload}
            self._shown_at, self._reply, self._last_id = None, None, qid
            if progress is not None:
                self.progress = dict(progress)
            self.version += 1
        self.on_change()
        return qid

    def wait(self, qid: int, timeout_s: float | None = None, stop: Callable[[], bool] | None = None, poll_s: float = 0.1) -> Reply | None:
        """Block until query `qid` is answered (the Reply), `timeout_s` has passed since it was posted
        (a `skip` by labeler `timeout`; the query is withdrawn), or `stop()` turns true (None; the
        query stays on screen)."""
        start = time.monotonic()
        with self._lock:
            while self._reply is None:
                if stop is not None and stop():
                    return None
                wait = poll_s
                if timeout_s is not None:
                    left = start + timeout_s - time.monotonic()
                    if left <= 0:
                        self._withdraw_locked(qid)
                        timed_out = Reply("skip", time.monotonic() - start, "timeout")
                        break
                    wait = min(wait, left)
                self._answered.wait(wait)
            else:
                timed_out = None
            reply, self._reply = self._reply, None
        if timed_out is not None:
            self.on_change()
            return timed_out
        return reply

    def finish(self, message: str) -> None:
        with self._lock:
            self._pending, self.done, self.message = None, True, message
            self.version += 1
        self.on_change()

    def _withdraw_locked(self, qid: int) -> None:
        if self._pending is not None and self._pending["id"] == qid:
            self._pending = None
            self.version += 1

    # --- the server's handlers ---------------------------------------------------------------
    def state(self, shown: bool = True) -> dict:
        """What the page shows now. `shown`: this response puts the query on a screen (the first
        such moment starts its response time)."""
        with self._lock:
            if shown and self._pending is not None and self._shown_at is None:
                self._shown_at = time.monotonic()
            mean = self._response_total / self.answered if self.answered else math.nan
            return {
                "version": self.version,
                "task": self.task,
                "question": self.question,
                "query": self._pending,
                "labeler": self.default_labeler,
                "progress": {**self.progress, "answered": self.answered, "mean_response_s": None if math.isnan(mean) else mean},
                "done": self.done,
                "message": self.message,
            }

    def submit(self, body: object) -> Reply:
        """Validate and record an answer {query_id, label, labeler?}; Invalid or Conflict otherwise."""
        if not isinstance(body, dict):
            raise Invalid("the answer must be a JSON object {query_id, label, labeler}")
        qid, label, labeler = body.get("query_id"), body.get("label"), body.get("labeler", "")
        if not isinstance(qid, int) or isinstance(qid, bool):
            raise Invalid("query_id must be an integer")
        if label not in LABELS:
            raise Invalid(f"label must be one of {', '.join(LABELS)}")
        if not isinstance(labeler, str) or len(labeler) > 200:
            raise Invalid("labeler must be a string of at most 200 characters")
        labeler = labeler.strip() or self.default_labeler or "anonymous"
        with self._lock:
            if self._pending is None or self._pending["id"] != qid:
                why = "already answered" if qid == self._last_id else "not the pending query"
                raise Conflict(f"query {qid} is {why}")
            now = time.monotonic()
            reply = Reply(label, now - (self._shown_at if self._shown_at is not None else now), labeler)
            self._reply, self._pending = reply, None
            self.answered += 1
            self._response_total += reply.response_s
            self.version += 1
            self._answered.notify_all()
        self.on_change()
        return reply
