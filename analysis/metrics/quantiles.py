"""Quantiles over the seeds of every x value at once: `np.nanquantile(values, qs, axis=0)` of a
(seeds, points) array, the same numbers, without numpy's per-column loop (with NaNs present it calls
a Python function per column: 90 % of a 100k-episode report's curve time).

The linear method (numpy's default), with numpy's two-sided interpolation, so results agree to the bit.
"""

from __future__ import annotations

import numpy as np


def _lerp(a: np.ndarray, b: np.ndarray, t: np.ndarray) -> np.ndarray:
    """numpy's `_lerp`: from a below t = 0.5, from b at and above it (exact at both ends)."""
    diff = b - a
    return np.where(t >= 0.5, b - diff * (1 - t), a + diff * t)


def nanquantile(values: np.ndarray, qs) -> np.ndarray:
    """(len(qs), points): each column's quantiles over its finite rows; NaN where a column has none."""
    values = np.asarray(values, dtype=np.float64)
    ordered = np.sort(values, axis=0)  # NaN sorts last
    n = (~np.isnan(values)).sum(axis=0)
    cols = np.arange(values.shape[1])
    out = np.full((len(qs), values.shape[1]), np.nan)
    has = n > 0
    for i, q in enumerate(qs):
        pos = q * (n - 1).clip(min=0)
        lo = np.floor(pos).astype(np.int64)
        hi = np.minimum(lo + 1, (n - 1).clip(min=0))
        a, b = ordered[lo, cols], ordered[hi, cols]
        out[i] = np.where(has, _lerp(a, b, pos - lo), np.nan)
    return out
