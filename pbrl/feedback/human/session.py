"""The labelling session between one asking thread (the training loop or `analysis.label`) and the
page's HTTP handlers: at most one pending query, the first valid answer to it wins.

Thread-safe, no server code: the asking thread calls `post` then `wait`; the server's handlers call
`state` and `submit`. `version` grows whenever what the page shows changes (a new query, an answer,
the end), so a page long-polls `state(since=version)` and redraws when it changes.

Durable answers: an asking thread that sets `confirm_s` calls `recorded()` once it has written and
flushed the answer `wait` gave it; `submit` (the page's HTTP 200) then returns only after that, so an
acknowledged answer survives a SIGKILL. Without `confirm_s`, `submit` returns as soon as the answer
is handed over (the behaviour before).
"""

from __future__ import annotations

import itertools
import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

LABELS = ("first", "second", "tie", "skip")  # a pair's answers
RANKING_LABELS = ("ranked", "skip")  # a ranking's (query kind "ranking": pbrl/feedback/shapes.py)


class Conflict(Exception):
    """An answer to a query that is not pending (stale, or already answered): HTTP 409."""


class Invalid(Exception):
    """A malformed answer: HTTP 422."""


class Unavailable(Exception):
    """An answer the run cannot record (it is stopping, or never confirmed the record): HTTP 503."""


STOPPING = "the run is stopping: this answer was not recorded (it is asked again when the run resumes)"


@dataclass
class Reply:
    """What a person answered to one query."""

    label: str  # first | second | tie | skip; for a ranking ranked | skip
    response_s: float  # seconds from the query first reaching a page to the answer
    labeler: str
    grade: int = 0  # a graded pair's strength, 1 .. G (0: none)
    order: tuple[int, ...] = ()  # a ranking: the ranked positions, best first
    groups: tuple[int, ...] = ()  # a ranking: each entry's tie group, 0 = best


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
        self.confirm_s: float | None = None  # set by an asking thread that calls recorded(): submit waits for it
        self.stopping = False  # a wait gave up on stop(): no answer is recorded any more
        self._answered_id = 0  # the last query a page answered
        self._recorded_id = 0  # the last answer the asking thread confirmed written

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

    def wait(
        self, qid: int, timeout_s: float | None = None, stop: Callable[[], bool] | None = None, poll_s: float = 0.1
    ) -> Reply | None:
        """Block until query `qid` is answered (the Reply), `timeout_s` has passed since it was posted
        (a `skip` by labeler `timeout`; the query is withdrawn), or `stop()` turns true (None; the
        query stays on screen)."""
        start = time.monotonic()
        with self._lock:
            while self._reply is None:
                if stop is not None and stop():
                    self.stopping = True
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

    def recorded(self, qid: int | None = None) -> None:
        """The answer to `qid` (default: the last one answered) is written and flushed: its page gets 200."""
        with self._lock:
            self._recorded_id = max(self._recorded_id, self._answered_id if qid is None else qid)
            self._answered.notify_all()

    def finish(self, message: str) -> None:
        with self._lock:
            self._pending, self.done, self.message = None, True, message
            self.version += 1
            self._answered.notify_all()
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
                "progress": {
                    **self.progress,
                    "answered": self.answered,
                    "mean_response_s": None if math.isnan(mean) else mean,
                },
                "done": self.done,
                "message": self.message,
            }

    def submit(self, body: object) -> Reply:
        """Validate and record an answer {query_id, label, labeler?} (a graded pair adds grade, a
        ranking order and groups: `shape_of`); Invalid, Conflict or Unavailable otherwise. With
        `confirm_s` set, returns only once the asking thread has called `recorded()` for it."""
        if not isinstance(body, dict):
            raise Invalid("the answer must be a JSON object {query_id, label, labeler}")
        check_utf8(body)
        qid, label, labeler = body.get("query_id"), body.get("label"), body.get("labeler", "")
        if not isinstance(qid, int) or isinstance(qid, bool):
            raise Invalid("query_id must be an integer")
        if label not in LABELS + RANKING_LABELS:
            raise Invalid(
                f"label must be one of {', '.join(LABELS)} (a pair) or {', '.join(RANKING_LABELS)} (a ranking)"
            )
        if not isinstance(labeler, str) or len(labeler) > 200:
            raise Invalid("labeler must be a string of at most 200 characters")
        labeler = labeler.strip() or self.default_labeler or "anonymous"
        with self._lock:
            self._check_open_locked(qid)
            grade, order, groups = shape_of(self._pending, label, body)
            now = time.monotonic()
            reply = Reply(
                label, now - (self._shown_at if self._shown_at is not None else now), labeler, grade, order, groups
            )
            self._reply, self._pending, self._answered_id = reply, None, qid
            self.answered += 1
            self._response_total += reply.response_s
            self.version += 1
            self._answered.notify_all()
        self.on_change()
        if self.confirm_s is not None:
            self._await_record(qid, self.confirm_s)
        return reply

    def _check_open_locked(self, qid: int) -> None:
        """Conflict or Unavailable unless `qid` is the pending query of a run that still records answers."""
        if qid == self._answered_id:
            raise Conflict(f"query {qid} is already answered")
        if self.stopping or self.done:
            raise Unavailable(STOPPING)
        if self._pending is None or self._pending["id"] != qid:
            why = "withdrawn (it timed out)" if qid == self._last_id else "not the pending query"
            raise Conflict(f"query {qid} is {why}")

    def _await_record(self, qid: int, timeout_s: float) -> None:
        """Block until the asking thread confirms the answer to `qid` written; Unavailable if the run
        stops first or does not confirm within `timeout_s`."""
        deadline = time.monotonic() + timeout_s
        with self._lock:
            while self._recorded_id < qid:
                left = deadline - time.monotonic()
                if self.done or self.stopping:
                    raise Unavailable("the run stopped before it recorded this answer (it is asked again on resume)")
                if left <= 0:
                    raise Unavailable(f"the run did not confirm this answer recorded within {timeout_s:g} s")
                self._answered.wait(left)


def check_utf8(body: dict) -> None:
    """Invalid if any string in the answer (a key or a value, at any depth) is not valid UTF-8:
    JSON's \\uD800 escapes decode to lone surrogates, which no log can store."""
    for key, value in body.items():
        stack = [key, value]
        while stack:
            item = stack.pop()
            if isinstance(item, dict):
                stack.extend(item.keys())
                stack.extend(item.values())
            elif isinstance(item, list):
                stack.extend(item)
            elif isinstance(item, str) and not _encodes(item):
                name = key if _encodes(key) else "a field name"
                raise Invalid(f"{name} must be valid UTF-8 text (it holds a lone surrogate)")


def _encodes(text: str) -> bool:
    try:
        text.encode("utf-8")
    except UnicodeEncodeError:
        return False
    return True


def _ints(value, name: str) -> list[int]:
    if not isinstance(value, list) or not all(isinstance(v, int) and not isinstance(v, bool) for v in value):
        raise Invalid(f"{name} must be a list of integers")
    return value


def shape_of(pending: dict, label: str, body: dict) -> tuple[int, tuple[int, ...], tuple[int, ...]]:
    """(grade, order, groups) of an answer to the pending query, checked against its kind:
    a pair (grade 1 .. len(grades) for first / second when the query offers grades, else none) or
    a ranking of len(items) episodes (order: distinct positions, all of them, or for a top-m query the
    best m and no more, save those tied with the m-th, as the synthetic teacher's `cut_top` gives them;
    groups: 0 first, each the one before or one more). Invalid otherwise."""
    if pending.get("kind") == "ranking":
        k, top = len(pending["items"]), pending.get("top")
        if label not in RANKING_LABELS:
            raise Invalid(f"a ranking's label must be one of {', '.join(RANKING_LABELS)}")
        if label == "skip":
            return 0, (), ()
        order, groups = _ints(body.get("order"), "order"), _ints(body.get("groups"), "groups")
        if len(set(order)) != len(order) or not all(0 <= i < k for i in order) or len(order) < (top or k):
            raise Invalid(
                f"order must list distinct positions 0 .. {k - 1}: {'at least ' + str(top) if top else 'all ' + str(k)} of them"
            )
        if len(groups) != len(order) or groups[0] != 0 or any(b - a not in (0, 1) for a, b in zip(groups, groups[1:])):
            raise Invalid(
                "groups must give each entry of order its tie group: 0 first, then each equal to the one before or one more"
            )
        if top and groups[-1] != groups[top - 1]:
            raise Invalid(
                f"a top-{top} ranking ranks {top} episodes, more only where tied with the last of them: got {len(order)}"
            )
        return 0, tuple(order), tuple(groups)
    if label not in LABELS:
        raise Invalid(f"a pair's label must be one of {', '.join(LABELS)}")
    n, grade = len(pending.get("grades") or ()), body.get("grade", 0)
    if not isinstance(grade, int) or isinstance(grade, bool):
        raise Invalid("grade must be an integer")
    want = (1, n) if n and label in ("first", "second") else (0, 0)
    if not want[0] <= grade <= want[1]:
        raise Invalid(f"grade must be in [{want[0]}, {want[1]}] for a {label} answer to this pair")
    return grade, (), ()
