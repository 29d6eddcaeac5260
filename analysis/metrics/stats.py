"""Small statistics for comparing settings over seeds, without scipy.

rank_sum_p   the exact two-sided Wilcoxon rank-sum (Mann-Whitney) test: under the null every
             split of the pooled values into groups of the two sizes is equally likely; p is
             the fraction of splits whose rank sum is at least as far from its mean as the
             observed one. Ties get their mean rank (the permutation distribution of mid-ranks,
             so the test stays exact with ties).
signed_rank_p the exact two-sided Wilcoxon signed-rank test of one sample (or of paired
             differences) against `mu`: zeros are dropped, |x - mu| gets mid-ranks, and under the
             null each of the 2^n sign patterns is equally likely; p is the fraction whose sum of
             positive ranks is at least as far from its mean as the observed one.
"""

from __future__ import annotations

from collections import Counter

import numpy as np
import pandas as pd


def rank_sum_p(a, b) -> float:
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    n1, n = len(a), len(a) + len(b)
    if n1 == 0 or len(b) == 0:
        return float("nan")
    ranks2 = (2 * pd.Series(np.concatenate([a, b])).rank().to_numpy()).astype(np.int64)  # doubled mid-ranks: integers
    observed = int(ranks2[:n1].sum())
    # counts[k][s]: the number of ways to pick k of the values seen so far with doubled rank sum s
    counts = [Counter() for _ in range(n1 + 1)]
    counts[0][0] = 1
    for r in ranks2:
        for k in range(min(n1, n) - 1, -1, -1):
            for s, c in counts[k].items():
                counts[k + 1][s + int(r)] += c
    dist = counts[n1]
    total = sum(dist.values())
    mean2 = n1 * (n + 1)  # the mean doubled rank sum
    far = abs(observed - mean2)
    return float(sum(c for s, c in dist.items() if abs(s - mean2) >= far - 1e-9) / total)


def signed_rank_p(x, mu: float = 0.0) -> float:
    d = np.asarray(x, dtype=np.float64) - mu
    d = d[np.isfinite(d) & (d != 0)]
    n = len(d)
    if n == 0:
        return float("nan") if len(np.asarray(x)) == 0 else 1.0
    ranks2 = (2 * pd.Series(np.abs(d)).rank().to_numpy()).astype(np.int64)  # doubled mid-ranks: integers
    observed = int(ranks2[d > 0].sum())
    dist = Counter({0: 1})  # doubled positive-rank sum -> the number of sign patterns giving it
    for r in ranks2:
        step = Counter()
        for s, c in dist.items():
            step[s] += c
            step[s + int(r)] += c
        dist = step
    total = 2**n
    mean2 = int(ranks2.sum()) / 2  # the mean doubled positive-rank sum
    far = abs(observed - mean2)
    return float(sum(c for s, c in dist.items() if abs(s - mean2) >= far - 1e-9) / total)
