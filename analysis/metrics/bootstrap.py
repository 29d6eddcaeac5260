"""Percentile bootstrap intervals over seeds (numpy only), for the claims (`analysis.metrics.claims`).

Each sample (one value per run) is resampled with replacement on its own, `RESAMPLES` times, by a
generator seeded with `SEED`, so an interval is the same on every machine and every call; the
statistic is computed on each resample and the interval is its `level` central quantiles
(numpy's default linear interpolation). Draw order: all resamples of the first sample, then of
the second (`rng.integers(0, n, size=(RESAMPLES, n))` per sample).

    interval(fn, *samples)      the interval of any statistic fn(*resampled) (vectorised: each
                                argument is (RESAMPLES, n_i); fn returns (RESAMPLES,))
    mean_interval(a)            of the mean of one sample
    difference_interval(a, b)   of mean(a) - mean(b)
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

RESAMPLES = 10_000
SEED = 20230901  # fixed: the intervals do not move between runs of the report
LEVEL = 0.95


def _clean(x) -> np.ndarray:
    x = np.asarray(x, dtype=np.float64)
    return x[np.isfinite(x)]


def draw(samples, resamples: int = RESAMPLES, seed: int = SEED) -> list[np.ndarray]:
    """Each sample resampled with replacement: a (resamples, n_i) array per sample, in order."""
    rng = np.random.default_rng(seed)
    return [s[rng.integers(0, len(s), size=(resamples, len(s)))] for s in samples]


def interval(
    fn: Callable[..., np.ndarray], *samples, resamples: int = RESAMPLES, seed: int = SEED, level: float = LEVEL
) -> tuple[float, float]:
    """(low, high): the percentile interval of fn over the resamples; NaNs where a sample is empty."""
    clean = [_clean(s) for s in samples]
    if not clean or any(len(s) == 0 for s in clean):
        return float("nan"), float("nan")
    values = np.asarray(fn(*draw(clean, resamples, seed)), dtype=np.float64)
    values = values[np.isfinite(values)]
    if not len(values):
        return float("nan"), float("nan")
    tail = (1.0 - level) / 2
    low, high = np.quantile(values, [tail, 1.0 - tail])
    return float(low), float(high)


def mean_interval(a, **kw) -> tuple[float, float]:
    return interval(lambda x: x.mean(axis=1), a, **kw)


def difference_interval(a, b, **kw) -> tuple[float, float]:
    """The interval of mean(a) - mean(b), a and b resampled independently (unpaired runs)."""
    return interval(lambda x, y: x.mean(axis=1) - y.mean(axis=1), a, b, **kw)
