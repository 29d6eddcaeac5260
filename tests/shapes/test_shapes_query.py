"""Which K episodes are ranked: uniform sets, and disagreement and entropy over the ranking, which
for K = 2 are the pair definitions of pbrl/feedback/query.py."""

from __future__ import annotations

import itertools
import math

import numpy as np

from pbrl.feedback import query as pairs
from pbrl.feedback import rank_query as query


def test_uniform_sets_are_distinct_and_uniform():
    rng, n, k, draws = np.random.default_rng(0), 6, 3, 30_000
    counts = np.zeros((k, n))
    for _ in range(draws):
        s = query.uniform_set(rng, n, k)
        assert len(set(s.tolist())) == k
        counts[np.arange(k), s] += 1
    p = 1 / n  # each position holds each episode equally often
    assert np.all(np.abs(counts / draws - p) < 4.5 * math.sqrt(p * (1 - p) / draws))


def test_k2_scores_are_the_pair_scores():
    rng = np.random.default_rng(1)
    members = rng.normal(0, 2, (3, 10))
    a, b = np.array([0, 3, 7, 2]), np.array([5, 1, 2, 9])
    sets = np.stack([a, b], axis=1)
    assert np.allclose(query.disagreement(members, sets), pairs.disagreement(members, a, b))
    assert np.allclose(query.entropy(members, sets), pairs.entropy(members, a, b))


def test_entropy_and_disagreement_of_three_by_hand():
    members = np.array([[0.0, 0.0, 0.0, 5.0], [0.0, 0.0, 0.0, -5.0]])
    assert np.isclose(query.entropy(members, np.array([[0, 1, 2]]))[0], math.log(6))  # all 6 orders equally likely
    # members disagree only about episode 3: P_k(3 > j) = sigmoid(+-5), std = |sigmoid(5) - sigmoid(-5)| / 2 on 2 of 3 pairs
    s = 1 / (1 + math.exp(-5))
    assert np.isclose(query.disagreement(members, np.array([[0, 1, 3]]))[0], (2 * (s - (1 - s)) / 2) / 3)
    w = np.exp([1.0, 0.0, -1.0])  # one member: the entropy of its Plackett-Luce distribution
    probs = []
    for o in itertools.permutations(range(3)):
        left, p = [0, 1, 2], 1.0
        for i in o:
            p *= w[i] / w[left].sum()
            left.remove(i)
        probs.append(p)
    assert np.isclose(
        query.entropy(np.array([[1.0, 0.0, -1.0]]), np.array([[0, 1, 2]]))[0], -sum(p * math.log(p) for p in probs)
    )


def test_selector_asks_distinct_candidates_best_first_then_uniform():
    rng = np.random.default_rng(2)
    members = rng.normal(0, 1, (2, 8))
    sel = query.SetSelector("disagreement", 12, 3, rng, members, 8)
    asked = [sel.next() for _ in range(12)]
    sets = [tuple(sorted(s.tolist())) for s, _ in asked]
    assert len(set(sets)) == 12 and all(len(set(s)) == 3 for s in sets)
    scores = [score for _, score in asked]
    assert scores == sorted(scores, reverse=True)
    assert np.allclose(scores, query.disagreement(members, np.array([s for s, _ in asked])))
    s, score = sel.next()  # candidates used up
    assert math.isnan(score) and len(set(s.tolist())) == 3
    everything = query.SetSelector("entropy", None, 3, np.random.default_rng(3), members, 8)
    assert everything._sets.shape == (math.comb(8, 3), 3)


def test_many_sets_are_drawn_without_listing_them():
    sets = query._candidates(np.random.default_rng(4), 32, 8, 50)  # C(32, 8) = 10.5 million
    assert sets.shape == (50, 8) and len({tuple(s) for s in sets.tolist()}) == 50
    assert all(list(s) == sorted(set(s)) for s in sets.tolist())
    assert np.allclose(
        query.entropy(np.zeros((1, 32)), sets[:3, :5]), math.log(120)
    )  # 5! equally likely orders, in chunks
