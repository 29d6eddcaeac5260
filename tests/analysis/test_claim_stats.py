"""The claims' statistics against hand computations: the bootstrap against a plain loop, the exact tests
against enumerations by hand and known values, and the verdict words."""

import itertools
import math

import numpy as np
import pytest

from analysis.metrics import bootstrap, stats, verdicts


def _loop_difference_interval(a, b, resamples, seed):
    """The percentile bootstrap written out: one resample at a time, one index at a time (the same draws
    in the same order as bootstrap.draw), then the 2.5 and 97.5 % points by linear interpolation."""
    rng = np.random.default_rng(seed)
    picks_a = [[a[rng.integers(0, len(a))] for _ in a] for _ in range(resamples)]
    picks_b = [[b[rng.integers(0, len(b))] for _ in b] for _ in range(resamples)]
    values = sorted(sum(x) / len(x) - sum(y) / len(y) for x, y in zip(picks_a, picks_b))

    def q(f):
        h = (len(values) - 1) * f
        lo = math.floor(h)
        return values[lo] + (h - lo) * (values[min(lo + 1, len(values) - 1)] - values[lo])

    return q(0.025), q(0.975)


def test_the_bootstrap_interval_is_the_plain_loops():
    a, b = [1.0, 2.0, 4.0], [0.0, 0.5]
    got = bootstrap.difference_interval(a, b, resamples=2000, seed=7)
    np.testing.assert_allclose(got, _loop_difference_interval(a, b, 2000, 7), rtol=0, atol=1e-12)


def test_the_bootstrap_interval_approaches_the_exact_bootstrap_distribution():
    """Four values resample to 256 equally likely tuples: the exact distribution of their means is known, so
    the 2.5 and 97.5 % points of 10,000 resamples must fall between its 1.5 and 3.5 % (96.5 and 98.5 %) points."""
    a = np.array([0.0, 1.0, 2.0, 7.0])
    means = np.sort([np.mean(t) for t in itertools.product(a, repeat=4)])

    def point(f):  # the exact distribution's inverse CDF
        return means[math.ceil(f * len(means)) - 1]

    low, high = bootstrap.mean_interval(a)  # 10,000 resamples, the fixed seed
    assert point(0.015) <= low <= point(0.035) and point(0.965) <= high <= point(0.985)
    assert bootstrap.mean_interval(a) == (low, high)  # the fixed seed: the same every call


def test_a_constant_sample_has_a_point_interval_and_an_empty_one_none():
    assert bootstrap.mean_interval([2.0, 2.0]) == (2.0, 2.0)
    assert all(math.isnan(v) for v in bootstrap.difference_interval([], [1.0]))


def _signed_rank_by_hand(d):
    """All 2^n sign patterns of |d|'s ranks (no ties here), two-sided."""
    ranks = np.argsort(np.argsort(np.abs(d))) + 1
    observed = ranks[np.asarray(d) > 0].sum()
    mean = ranks.sum() / 2
    sums = [sum(r for r, s in zip(ranks, signs) if s) for signs in itertools.product([0, 1], repeat=len(d))]
    return np.mean([abs(s - mean) >= abs(observed - mean) for s in sums])


def test_the_signed_rank_p_is_the_enumeration():
    for d in ([1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0], [0.5, -1.5, 2.5, 3.5, -4.5], [-1.0, -2.0, 3.0]):
        assert stats.signed_rank_p(d) == pytest.approx(_signed_rank_by_hand(d))
    assert stats.signed_rank_p([1.0] * 8) == 2 / 256  # all one sign: the two extreme patterns of 256
    assert stats.signed_rank_p([3.0, 5.0], mu=3.0) == 1.0  # the zero is dropped: one difference left


def test_the_rank_sum_p_has_its_known_values():
    assert stats.rank_sum_p([1, 2, 3, 4], [5, 6, 7, 8]) == pytest.approx(2 / 70)  # C(8, 4) = 70 splits
    assert stats.rank_sum_p(range(8), range(8, 16)) == pytest.approx(2 / 12870)
    assert stats.rank_sum_p([1, 3], [2, 4]) == pytest.approx(4 / 6)


def test_verdict_words_follow_significance_and_direction():
    up = verdicts.two_sample([5, 6, 7, 8], [1, 2, 3, 4])
    assert (up.verdict, up.n, up.effect) == ("yes", "4 vs 4", 4.0) and up.ci_low > 0
    assert verdicts.two_sample([1, 2, 3, 4], [5, 6, 7, 8]).verdict == "no"
    assert verdicts.two_sample([2, 4], [1, 3]).verdict == "holds on means (p = 0.67)"
    assert verdicts.two_sample([1, 3], [2, 4]).verdict == "not decided (p = 0.67)"
    assert verdicts.two_sample([], [1.0]).verdict == "n/a"


def test_a_band_is_tested_against_the_edge_that_decides():
    inside = verdicts.band([14.0, 14.1, 13.9, 14.2, 13.8, 14.05], 12.5, 15.5)
    assert inside.verdict == "yes" and inside.p == pytest.approx(2 / 64)
    assert verdicts.band([16.0, 17, 18, 19, 20, 21], 12.5, 15.5).verdict == "no"
    assert verdicts.band([15.6, 16.0], 12.5, 15.5).verdict == "not decided (p = 0.5)"  # above, too few runs to say
    assert verdicts.band([-1.5, -1.6], -np.inf, -1.23).verdict.startswith("holds on means")


def test_an_equality_needs_its_interval_within_the_margin():
    flat = verdicts.paired([1.0, 1.01, 0.99, 1.0], [1.0, 1.0, 1.0, 1.0])
    assert verdicts.equal(flat, 0.1).verdict == "yes"
    moved = verdicts.paired([2.0, 2.1, 2.2, 2.3, 2.4, 2.5], [1.0] * 6)
    assert moved.p == pytest.approx(2 / 64) and verdicts.equal(moved, 0.1).verdict == "no"
