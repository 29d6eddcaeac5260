"""Query selection: disagreement and entropy scores by hand; candidates; best remaining first."""

from __future__ import annotations

import math

import numpy as np

from pbrl.feedback import query


def _sig(x):
    return 1 / (1 + math.exp(-x))


def test_scores_by_hand():
    members = np.array([[0.0, 1.0, 3.0], [0.0, -1.0, 3.0]])  # K = 2 members, N = 3 episodes
    a, b = np.array([0, 0, 1]), np.array([1, 2, 2])
    p = np.array([[_sig(-1), _sig(-3), _sig(-2)], [_sig(1), _sig(-3), _sig(-4)]])
    np.testing.assert_allclose(query.pair_probabilities(members, a, b), p)
    np.testing.assert_allclose(query.disagreement(members, a, b), np.abs(p[0] - p[1]) / 2)  # std of two values
    m = p.mean(axis=0)
    np.testing.assert_allclose(query.entropy(members, a, b), -(m * np.log(m) + (1 - m) * np.log(1 - m)))
    assert query.entropy(members, a, b)[0] == np.log(2)  # mean P exactly 1/2: the largest entropy
    assert query.entropy(np.array([[0.0, 1e4]]), np.array([0]), np.array([1]))[0] == 0.0  # P = 0: no NaN


def test_selector_asks_best_remaining_then_falls_back_to_uniform():
    rng = np.random.default_rng(0)
    members = np.array([[0.0, 0.1, 5.0, 9.0], [0.0, -0.1, 9.0, 5.0]])
    sel = query.Selector("disagreement", None, rng, members, 4)
    asked = [sel.next() for _ in range(6)]
    a = np.array([x[0] for x in asked])
    b = np.array([x[1] for x in asked])
    scores = [x[2] for x in asked]
    np.testing.assert_allclose(scores, query.disagreement(members, a, b))
    assert scores == sorted(scores, reverse=True)
    assert {frozenset(p) for p in zip(a, b)} == {frozenset(p) for p in [(0, 1), (0, 2), (0, 3), (1, 2), (1, 3), (2, 3)]}
    assert {frozenset(asked[0][:2])} == {frozenset((2, 3))}  # the members swap 2 and 3: most disagreement
    i, j, s = sel.next()  # all 6 used: uniform pairs with NaN score
    assert i != j and math.isnan(s)


def test_candidates_are_a_distinct_uniform_subset():
    n, m = 32, 50
    seen = np.zeros(n * (n - 1) // 2)
    for seed in range(200):
        sel = query.Selector("entropy", m, np.random.default_rng(seed), np.zeros((2, n)), n)
        pairs = {frozenset((int(x), int(y))) for x, y in zip(sel._a, sel._b)}
        assert len(pairs) == m and all(len(p) == 2 for p in pairs)
        iu, ju = np.triu_indices(n, 1)
        for k, (x, y) in enumerate(zip(iu, ju)):
            seen[k] += frozenset((int(x), int(y))) in pairs
    # each pair is a candidate with probability m / 496; 200 draws: mean 20.2, sd ~4.4
    assert abs(seen.mean() - 200 * m / 496) < 1e-9 and seen.min() >= 3 and seen.max() <= 42
