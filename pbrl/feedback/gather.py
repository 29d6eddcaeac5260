"""A generation's feedback (sections 3 and 4 of the paper): ask the teacher, log every answer,
train the model on them. One gatherer for every query shape (pbrl/feedback/shapes.py: pairs,
graded pairs, rankings of K episodes); the steps, in the order the run's random draws follow:

  1. the schedule's plan for this generation (pbrl/feedback/schedule.py; a ranking is one query);
  2. per query: a uniform probe or the query method's pick, from the "query" stream;
  3. the teacher's answer (pbrl/feedback/teacher.py; a person's: pbrl/feedback/human);
  4. the model's fresh prediction of it, before the answer joins the buffer: an accuracy for the
     round's record and a hit for the plan's early-stopping streak;
  5. its record (/preference or /ranking), on disk at once when a person gave it; skipped
     queries are logged but never trained on;
  6. the answered queries join the model's buffer; the training round takes
     train.steps_per_generation + train.steps_per_preference per preference-equivalent answered
     (so that equal teacher effort buys equal steps), then its /model record.
"""

from __future__ import annotations

from contextlib import AbstractContextManager
from typing import Protocol

import numpy as np

from pbrl.config import RunConfig
from pbrl.evolution.rollout import Episodes
from pbrl.feedback import schedule
from pbrl.feedback.shapes import Answered, shape_of
from pbrl.feedback.teacher import Teacher
from pbrl.log.writer import RunLog
from pbrl.models.return_model import Prediction, SelectionSignal, nanmean


class Stop(Protocol):
    """The run's stop request (pbrl.job.signals.StopRequest)."""

    def check(self) -> None: ...
    def interruptible(self) -> AbstractContextManager: ...


class Learner(SelectionSignal, Protocol):
    """A selection signal that learns (`learns` true): pbrl.models.return_model.ReturnModel and its kinds."""

    def train_round(self, steps: int, rng: np.random.Generator, generation: int) -> tuple[np.ndarray, np.ndarray]: ...


class Context(Protocol):
    """What the gatherer uses of the run (pbrl/loop_state.py's Parts has it)."""

    cfg: RunConfig
    rng: dict[str, np.random.Generator]
    log: RunLog
    signal: Learner
    teacher: Teacher
    stop: Stop


def feedback(
    run: Context, g: int, eps: Episodes, pred: Prediction, first_episode: int, preferences: int, train_episodes: int
) -> int:
    """Generation g's queries between its training episodes `eps` (the first is episode
    `first_episode` of the run; `pred` their prediction), each logged, then the training round;
    returns the queries asked so far in the run."""
    cfg, rng, log, teacher = run.cfg, run.rng["query"], run.log, run.teacher
    shape, n = shape_of(cfg), eps.returns.shape[0]
    plan = schedule.Plan(cfg, preferences, train_episodes)
    selector = shape.selector(rng, pred.members, n)
    first, answered, accuracies = preferences, [], []
    while plan.more():
        run.stop.check()
        probe = plan.probe()
        positions, score = shape.draw(selector, rng, n, probe)
        query = shape.query(eps, positions, g, preferences, first_episode)
        answer = shape.answer(teacher, query)
        accuracy, hit = shape.fresh(pred.predicted, positions, answer)
        plan.record(hit, probe)
        shape.record(log, query, answer, pred.predicted, positions, score, teacher.source)
        if teacher.source == "human":
            log.flush()  # a person's answer is on disk the moment it arrives
            teacher.recorded()  # only now does the page send its 200
        preferences += 1
        accuracies.append(accuracy)
        if answer.label != "skip":
            answered.append(Answered(positions, answer))
    equivalents = shape.learn(run.signal, pred, answered)
    train_round(run, g, train_episodes, preferences, preferences - first, equivalents, accuracies, plan)
    return preferences


def train_round(
    run: Context,
    g: int,
    train_episodes: int,
    preferences: int,
    queries: int,
    equivalents: int,
    accuracies: list[float],
    plan: schedule.Plan,
) -> None:
    """The generation's training round after its `queries` (worth `equivalents` preferences), then its /model record."""
    cfg = run.cfg
    steps = cfg.train.steps_per_generation + cfg.train.steps_per_preference * equivalents
    with run.stop.interruptible():  # a stop request raises at once: the supervisor undoes every step
        losses, train_accuracies = run.signal.train_round(steps, run.rng["minibatch"], g)
    run.log.model_round(
        round=g,
        generation=g,
        episodes=train_episodes,
        preferences=preferences,
        queries=queries,
        fresh_accuracy=nanmean(accuracies),
        loss=nanmean(losses),
        train_accuracy=nanmean(train_accuracies),
        steps=len(losses),
        decision=plan.decision,
        streak=plan.streak,
    )
