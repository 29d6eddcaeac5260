"""Query shapes: what differs between a pair, a graded pair and a ranking of K episodes (issue 24;
README "Rankings and graded preferences"). Everything else, in order, is pbrl/feedback/gather.py's.

A query is K of this generation's training episodes, given by their positions (K,) in its batch.
A `Shape` says, for its K:

    selector / draw   which K episodes: a uniform probe, or the query method's next pick
                      (pairs: pbrl/feedback/query.py; rankings: pbrl/feedback/rank_query.py)
    query / answer    what the teacher is shown and how it answers (pbrl/feedback/teacher.py)
    fresh             the model's prediction of the answer before it has seen it: (accuracy, hit)
    record            its log record: /preference for pairs, /ranking for K > 2
    learn             the answered queries into the model's buffer; the preference-equivalents
                      they count for (a pair 1, a ranking of K K - 1, a top-m one m)

Pairs (query.k = 2), with grades when teacher.grades (pbrl/feedback/grades.py; the model is then
pbrl/models/shaped.py's GradedModel); Rankings (query.k > 2; RankingModel, and the ranking's
teacher in pbrl/feedback/rank_teacher.py). A ranking's fresh accuracy is the mean over its implied
pairs (pbrl.models.rank_math.pair_hits: ties and pairs of unranked episodes left out), and it
is a hit for the early-stopping streak only when every such pair is right.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from pbrl.config import RunConfig
from pbrl.evolution.rollout import Episodes
from pbrl.feedback import query as pair_query
from pbrl.feedback import rank_query
from pbrl.feedback.ranking import RankAnswer, RankQuery, oracle
from pbrl.feedback.teacher import Answer, Query, Teacher, oracle_labels
from pbrl.log.writer import RunLog
from pbrl.models.rank_math import LABELS, correct, equivalents, pair_hits
from pbrl.models.return_model import Prediction, nanmean

# Choices of issue 24, written into a log's metadata `choices` when the run uses them (pbrl/loop.py).
CHOICES = {
    "ranking_likelihood": "Plackett-Luce on predicted returns; ties: the tied episodes share a stage whose target is uniform over them (the Bradley-Terry tie target 0.5 for K = 2); top-m: unranked episodes stay in every stage's denominator",
    "ranking_steps": "train.steps_per_preference steps per preference-equivalent answered: a ranking of K counts K - 1, a top-m one m",
    "ranking_hit": "a ranking's fresh prediction is a hit for early stopping when every implied (non-tie) pair is predicted right",
    "ranking_mistake": "eps_mistake swaps two neighbouring tie groups drawn uniformly; eps_equal ties neighbours in the answered order (single linkage)",
}
GRADE_CHOICES = {
    "graded_likelihood": "cumulative-logit (proportional odds) model of the signed grade on R_a - R_b, learned cutpoints per member started at 1, 2, .., G",
    "grades": "teacher.grades thresholds in units of the return scale on |G_a - G_b|: below the first equal, then one grade per threshold reached",
}


def choices(cfg: RunConfig) -> dict[str, str]:
    """The entries a run adds to CHOICES: none for pairs without grades (the default)."""
    return {**(CHOICES if cfg.query.k > 2 else {}), **(GRADE_CHOICES if cfg.teacher.grades else {})}


@dataclass(frozen=True)
class Answered:
    """One answered (not skipped) query: its episodes' positions in the generation's batch, the answer."""

    positions: tuple[int, int] | np.ndarray  # (K,)
    answer: Answer | RankAnswer


class Shape(Protocol):
    """One query shape (module docstring); `draw` and `answer` are the only ones that draw randomness."""

    def selector(self, rng: np.random.Generator, members: np.ndarray | None, n: int): ...
    def draw(self, selector, rng: np.random.Generator, n: int, probe: bool) -> tuple: ...
    def query(self, eps: Episodes, positions, generation: int, preference: int, first_episode: int): ...
    def answer(self, teacher: Teacher, query) -> Answer | RankAnswer: ...
    def fresh(self, predicted: np.ndarray, positions, answer) -> tuple[float, float]: ...
    def record(self, log: RunLog, query, answer, predicted: np.ndarray, positions, score: float, source: str): ...
    def learn(self, model, pred: Prediction, answered: list[Answered]) -> int: ...


def shape_of(cfg: RunConfig) -> Shape:
    return Rankings(cfg) if cfg.query.k > 2 else Pairs(cfg)


def _prob_first(predicted: np.ndarray, i: int, j: int) -> float:
    """Equation (2) on predicted returns: P(i preferred to j)."""
    return 1.0 / (1.0 + np.exp(predicted[j] - predicted[i]))


@dataclass(frozen=True)
class Pairs:
    """K = 2: first | second | tie | skip, with the answer's grade when teacher.grades."""

    cfg: RunConfig

    def selector(self, rng, members, n) -> pair_query.Selector:
        return pair_query.Selector(self.cfg.query.name, self.cfg.query.candidates, rng, members, n)

    def draw(self, selector, rng, n, probe) -> tuple[tuple[int, int], float]:
        if probe:
            return pair_query.uniform_pair(rng, n), math.nan
        i, j, score = selector.next()
        return (i, j), score

    def query(self, eps, positions, generation, preference, first_episode) -> Query:
        i, j = positions
        ti, tj = int(eps.lengths[i]), int(eps.lengths[j])  # each episode's real steps, without the padding
        return Query(
            task=self.cfg.task.name,
            generation=generation,
            preference=preference,
            episode_a=first_episode + i,
            episode_b=first_episode + j,
            obs_a=eps.obs[i, :ti],
            obs_b=eps.obs[j, :tj],
            actions_a=eps.actions[i, :ti],
            actions_b=eps.actions[j, :tj],
            rewards_a=eps.rewards[i, :ti],
            rewards_b=eps.rewards[j, :tj],
            return_a=float(eps.returns[i]),
            return_b=float(eps.returns[j]),
        )

    def answer(self, teacher, query) -> Answer:
        return teacher.answer(query)

    def fresh(self, predicted, positions, answer) -> tuple[float, float]:
        if answer.label == "skip":
            return math.nan, math.nan
        p = _prob_first(predicted, *positions)
        hit = float(correct(np.array([p]), np.array([LABELS[answer.label]]))[0])
        return hit, hit

    def record(self, log, query, answer, predicted, positions, score, source) -> None:
        log.preference(
            preference=query.preference,
            generation=query.generation,
            episode_a=query.episode_a,
            episode_b=query.episode_b,
            label=answer.label,
            prob_first=float(_prob_first(predicted, *positions)),
            return_a=query.return_a,
            return_b=query.return_b,
            oracle_label=oracle_labels(np.array([query.return_a]), np.array([query.return_b]))[0],
            source=source,
            query_score=score,
            response_s=answer.response_s,
            labeler=answer.labeler,
            grade=answer.grade,
        )

    def learn(self, model, pred, answered) -> int:
        """model: a ReturnModel, or a GradedModel with teacher.grades (its `add` takes the grades too)."""
        a = np.array([q.positions[0] for q in answered], dtype=np.int64)
        b = np.array([q.positions[1] for q in answered], dtype=np.int64)
        targets = np.array([LABELS[q.answer.label] for q in answered], dtype=np.float32)
        grades = np.array([q.answer.grade for q in answered], dtype=np.int64)
        graded = {"grades": grades} if self.cfg.teacher.grades else {}
        model.add(pred.features[a], pred.features[b], targets, pred.lengths[a], pred.lengths[b], **graded)
        return len(answered)


@dataclass(frozen=True)
class Rankings:
    """K > 2: a ranking (order, ties, top-m) or skip (pbrl/feedback/ranking.py)."""

    cfg: RunConfig

    @property
    def k(self) -> int:
        return self.cfg.query.k

    def selector(self, rng, members, n) -> rank_query.SetSelector:
        return rank_query.SetSelector(self.cfg.query.name, self.cfg.query.candidates, self.k, rng, members, n)

    def draw(self, selector, rng, n, probe) -> tuple[np.ndarray, float]:
        return (rank_query.uniform_set(rng, n, self.k), math.nan) if probe else selector.next()

    def query(self, eps, positions, generation, preference, first_episode) -> RankQuery:
        steps = [int(eps.lengths[i]) for i in positions]  # each episode's real steps, without the padding
        return RankQuery(
            task=self.cfg.task.name,
            generation=generation,
            preference=preference,
            episodes=[first_episode + int(i) for i in positions],
            obs=[eps.obs[i, :t] for i, t in zip(positions, steps)],
            actions=[eps.actions[i, :t] for i, t in zip(positions, steps)],
            rewards=[eps.rewards[i, :t] for i, t in zip(positions, steps)],
            returns=eps.returns[positions].astype(np.float64),
            top=self.cfg.query.top,
        )

    def answer(self, teacher, query) -> RankAnswer:
        return teacher.rank(query)

    def fresh(self, predicted, positions, answer) -> tuple[float, float]:
        if answer.label == "skip":
            return math.nan, math.nan
        accuracy = nanmean(pair_hits(predicted[positions], answer.ranks(self.k)))
        return accuracy, math.nan if math.isnan(accuracy) else float(accuracy == 1.0)

    def record(self, log, query, answer, predicted, positions, score, source) -> None:
        oracle_order, oracle_groups = oracle(query.returns)
        log.ranking(
            preference=query.preference,
            generation=query.generation,
            episodes=query.episodes,
            label=answer.label,
            order=answer.order,
            groups=answer.groups,
            returns=query.returns.tolist(),
            oracle_order=oracle_order.tolist(),
            oracle_groups=oracle_groups.tolist(),
            predicted=predicted[positions].tolist(),
            top=self.cfg.query.top or 0,
            source=source,
            query_score=score,
            response_s=answer.response_s,
            labeler=answer.labeler,
        )

    def learn(self, model, pred, answered) -> int:
        """model: a RankingModel (pbrl/models/shaped.py)."""
        sets = np.array([q.positions for q in answered], dtype=np.int64).reshape(-1, self.k)
        ranks = np.array([q.answer.ranks(self.k) for q in answered], dtype=np.int64).reshape(-1, self.k)
        model.add_rankings(pred.features[sets], ranks, pred.lengths[sets])
        return equivalents(self.k, self.cfg.query.top) * len(answered)
