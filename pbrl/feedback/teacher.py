"""Teachers: who answers a query, and the synthetic one.

Interface (`Teacher`; what the feedback gatherer uses; the human teacher, pbrl/feedback/human, implements
the same; pbrl/feedback/teachers.py's `make` picks one):

    with teachers.make(cfg, rng) as teacher:            # a context manager; close() ends it
        teacher.attach(stop_requested, previous_logs, g)  # before the first query (a person's page)
        answer = teacher.answer(query)                  # one pair at a time
        answer = teacher.rank(rank_query)               # one ranking of K > 2 episodes at a time
    teacher.source                                      # "synthetic" | "human", logged per preference

`Query` carries what a judge may look at: both episodes' observations (T, obs_dim), actions
(T, act_dim) and rewards (T,), their global episode indices, the generation, the preference index
and the task name, plus the true returns (what the synthetic teacher judges; a human page must not
show them). `Answer.label` is first | second | tie | skip (skip: no answer, the pair is logged but
never trained on); `response_s` is the seconds a person took (NaN for synthetic), `labeler` who
answered ("" for synthetic).

The synthetic teacher has B-Pref's knobs (Lee et al. 2021), applied in this order to episodes a, b:
  1. gamma: it judges G = sum_{t=1..T} gamma^(T-t) r_t (the last step weighs 1; gamma = 1: the return);
  2. skip_below: if max(G_a, G_b) < skip_below, the answer is skip;
  3. beta: finite, a prefers with P = 1 / (1 + exp(-beta (G_a - G_b) / s)); inf, the higher G wins,
     equal G is a tie;
  4. eps_mistake: first/second is flipped with this probability (ties are not);
  5. eps_equal: if |G_a - G_b| < eps_equal * s the answer is a tie;
  6. grades (graded pairs, pbrl/feedback/grades.py): |G_a - G_b| / s below the first threshold is a
     tie, else the answer's grade is the number of thresholds it reaches.
Rankings of K > 2 episodes: `rank`, with the same knobs (pbrl/feedback/rank_teacher.py, given the
judged returns).
s = the run's return scale. Its randomness comes from the run's "teacher" stream only.
`oracle_labels` is the perfect teacher (true returns compared), logged beside every answer.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

import numpy as np

from pbrl.config import TeacherConfig
from pbrl.feedback import grades as grading
from pbrl.feedback import rank_teacher
from pbrl.feedback.ranking import RankAnswer, RankQuery

ANSWERS = ("first", "second", "tie", "skip")


@dataclass(kw_only=True)
class Query:
    """One pair to judge."""

    task: str
    generation: int
    preference: int  # index over the run
    episode_a: int  # global episode indices (as in the log)
    episode_b: int
    obs_a: np.ndarray  # (T, obs_dim)
    obs_b: np.ndarray
    actions_a: np.ndarray  # (T, act_dim)
    actions_b: np.ndarray
    rewards_a: np.ndarray  # (T,) float32
    rewards_b: np.ndarray
    return_a: float  # true returns (float64 sums of the rewards); not for a human's eyes
    return_b: float


class AnswerInterrupted(RuntimeError):
    """A teacher gave up waiting for an answer because the run was asked to stop (SIGTERM, Ctrl-C);
    the loop goes back to the generation's start, writes a checkpoint there and closes the log."""


@dataclass
class Answer:
    label: str  # first | second | tie | skip
    response_s: float = math.nan  # seconds a person took; NaN for synthetic
    labeler: str = ""  # who answered; "" for synthetic
    grade: int = (
        0  # teacher.grades: the strength of a first/second answer, 1 .. G (pbrl/feedback/grades.py); 0 for none
    )


class Teacher(Protocol):
    """Who answers the run's queries (module docstring); a context manager."""

    source: str  # "synthetic" | "human", logged with every answer

    def attach(
        self, stop_requested: Callable[[], bool], previous_logs: Iterable[Path], start_generation: int
    ) -> int: ...
    def answer(self, query: Query) -> Answer: ...
    def rank(self, query: RankQuery) -> RankAnswer: ...
    def recorded(self) -> None: ...  # the last answer is written and flushed: a person's page may acknowledge it
    def close(self) -> None: ...
    def __enter__(self) -> Teacher: ...
    def __exit__(self, *exc) -> None: ...


def oracle_labels(return_a: np.ndarray, return_b: np.ndarray) -> list[str]:
    """(n,), (n,) true returns -> 'first' | 'second' | 'tie' each: the perfect teacher."""
    return [("first", "tie", "second")[1 - int(s)] for s in np.sign(np.asarray(return_a) - np.asarray(return_b))]


def judged_returns(rewards: np.ndarray, true_returns: np.ndarray, gamma: float) -> np.ndarray:
    """rewards (n, T), true returns (n,) -> G^gamma (n,) float64: sum_t gamma^(T-t) r_t.
    gamma = 1 gives the true returns themselves (the same float64 numbers)."""
    if gamma == 1.0:
        return np.asarray(true_returns, dtype=np.float64)
    t = rewards.shape[-1]
    weights = gamma ** np.arange(t - 1, -1, -1, dtype=np.float64)  # gamma^(T-t), t = 1..T
    return np.asarray(rewards, dtype=np.float64) @ weights


class SyntheticTeacher:
    """B-Pref's scripted teacher; `labels` is the vectorised core, `answer` one query of it."""

    source = "synthetic"

    def __init__(self, cfg: TeacherConfig, return_scale: float, rng: np.random.Generator):
        self.cfg, self.scale, self.rng = cfg, float(return_scale), rng

    def labels(self, g_a: np.ndarray, g_b: np.ndarray) -> list[str]:
        """Judged returns G^gamma (n,), (n,) -> n labels, drawing from the teacher's stream."""
        c, s = self.cfg, self.scale
        g_a, g_b = np.asarray(g_a, dtype=np.float64), np.asarray(g_b, dtype=np.float64)
        diff = g_a - g_b
        n = diff.shape[0]
        if math.isinf(c.beta):
            first = np.sign(diff)  # 1 first, -1 second, 0 tie
        else:
            p = 1.0 / (1.0 + np.exp(-c.beta * diff / s))
            first = np.where(self.rng.random(n) < p, 1.0, -1.0)
        if c.eps_mistake > 0:
            first = np.where(self.rng.random(n) < c.eps_mistake, -first, first)  # -0 stays a tie
        if c.eps_equal > 0:
            first = np.where(np.abs(diff) < c.eps_equal * s, 0.0, first)
        out = [("second", "tie", "first")[int(f) + 1] for f in first]
        if c.skip_below is not None:
            skip = np.maximum(g_a, g_b) < c.skip_below
            out = ["skip" if k else label for k, label in zip(skip, out)]
        return out

    def answer(self, query: Query) -> Answer:
        # Each episode on its own: a gymnasium task's episodes may differ in length (gamma^(T-t) with its own T).
        g = [
            judged_returns(np.asarray(r)[None], np.array([ret]), self.cfg.gamma)[0]
            for r, ret in ((query.rewards_a, query.return_a), (query.rewards_b, query.return_b))
        ]
        label = self.labels(np.array(g[:1]), np.array(g[1:]))[0]
        if not self.cfg.grades:
            return Answer(label)
        label, grade = grading.graded(label, g[0] - g[1], self.cfg.grades, self.scale)
        return Answer(label, grade=grade)

    def rank(self, query: RankQuery) -> RankAnswer:
        """A ranking of query.k > 2 episodes (pbrl/feedback/rank_teacher.py)."""
        g = np.array(
            [
                judged_returns(np.asarray(r)[None], np.array([ret]), self.cfg.gamma)[0]
                for r, ret in zip(query.rewards, query.returns)
            ]
        )
        return rank_teacher.rank(self.cfg, self.scale, self.rng, g, query.top)

    def attach(
        self, stop_requested: Callable[[], bool], previous_logs: Iterable[Path] = (), start_generation: int = 0
    ) -> int:
        """Nothing to wait for, nothing to take back: a script answers again as it did."""
        return 0

    def recorded(self) -> None:
        pass

    def close(self) -> None:
        pass

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()
