"""A generation's ranking queries (query.k > 2): pbrl/loop.py's `_feedback` for K episodes a query.

The same steps as for pairs: the schedule's plan (pbrl/feedback/schedule.py: a ranking is one query), uniform
probes and the query method's picks (pbrl/feedback/rank_query.py), the teacher's answer (`teacher.rank`),
one `/ranking` record each, then the answered rankings join the buffer and the model takes its
training round: train.steps_per_preference steps per preference-equivalent answered (a ranking of
K counts K - 1, a top-m one m: `equivalents`), so that equal teacher effort buys equal steps.

A fresh prediction's correctness is over the ranking's implied pairs: its accuracy is the mean of
their hits (pbrl.models.bradley_terry.correct: ties and pairs of unranked episodes left out), and it
counts toward the early-stopping streak as a hit only when every such pair is right.
"""

from __future__ import annotations

import math

import numpy as np

from pbrl.feedback import rank_query as query
from pbrl.feedback import schedule
from pbrl.feedback.ranking import RankQuery, equivalents, oracle, pair_hits
from pbrl.models.return_model import nanmean


def feedback(parts, g: int, eps, pred, first_train: int, preferences: int, train_episodes: int) -> int:
    """Ask this generation's rankings, log each, train on the answered ones; returns the queries asked so far in the run."""
    cfg, rng, log, model = parts.cfg, parts.rng, parts.log, parts.signal
    n, k = eps.returns.shape[0], cfg.query.k
    plan = schedule.Plan(cfg, preferences, train_episodes)
    selector = query.SetSelector(cfg.query.name, cfg.query.candidates, k, rng["query"], pred.members, n)
    first = preferences
    asked, ranks, accuracies = [], [], []
    while plan.more():
        parts.stop.check()
        probe = plan.probe()
        idx, score = (query.uniform_set(rng["query"], n, k), math.nan) if probe else selector.next()
        steps = [int(eps.lengths[i]) for i in idx]  # each episode's real steps, without the padding
        ask = RankQuery(
            cfg.task.name,
            g,
            preferences,
            [first_train + int(i) for i in idx],
            [eps.obs[i, :t] for i, t in zip(idx, steps)],
            [eps.actions[i, :t] for i, t in zip(idx, steps)],
            [eps.rewards[i, :t] for i, t in zip(idx, steps)],
            eps.returns[idx].astype(np.float64),
            cfg.query.top,
        )
        answer = parts.teacher.rank(ask)
        predicted = pred.predicted[idx]
        accuracy, hit = math.nan, math.nan
        if answer.label != "skip":
            pairs = pair_hits(predicted, answer.ranks(k))
            accuracy = nanmean(pairs)
            hit = math.nan if math.isnan(accuracy) else float(accuracy == 1.0)
        plan.record(hit, probe)
        oracle_order, oracle_groups = oracle(ask.returns)
        log.ranking(
            preference=preferences,
            generation=g,
            episodes=ask.episodes,
            label=answer.label,
            order=answer.order,
            groups=answer.groups,
            returns=ask.returns.tolist(),
            oracle_order=oracle_order.tolist(),
            oracle_groups=oracle_groups.tolist(),
            predicted=predicted.tolist(),
            top=cfg.query.top or 0,
            source=parts.teacher.source,
            query_score=score,
            response_s=answer.response_s,
            labeler=answer.labeler,
        )
        if parts.teacher.source == "human":
            log.flush()  # a person's answer is on disk the moment it arrives
        preferences += 1
        accuracies.append(accuracy)
        if answer.label != "skip":  # a skipped ranking is logged, never trained on
            asked.append(idx), ranks.append(answer.ranks(k))
    sets = np.array(asked, dtype=np.int64).reshape(-1, k)
    model.add_rankings(pred.features[sets], np.array(ranks, dtype=np.int64).reshape(-1, k), pred.lengths[sets])
    from pbrl.loop import train_round  # pbrl.loop imports this module

    train_round(
        parts, g, train_episodes, preferences, first, equivalents(k, cfg.query.top) * len(ranks), accuracies, plan
    )
    return preferences
