"""analysis.metrics.quantiles.nanquantile gives numpy's nanquantile, to the bit."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from analysis.metrics.quantiles import nanquantile


@pytest.mark.parametrize("seed", range(20))
def test_equals_numpy_with_nans_ties_and_empty_columns(seed):
    rng = np.random.default_rng(seed)
    seeds, points = int(rng.integers(1, 9)), int(rng.integers(1, 50))
    values = rng.normal(size=(seeds, points)).round(int(rng.integers(0, 3)))  # rounding makes ties
    values[rng.random(values.shape) < 0.3] = np.nan
    values[:, 0] = np.nan  # a column no run reached
    qs = [0.0, 0.25, 0.5, 0.75, 1.0, float(rng.random())]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # numpy warns on the all-NaN column
        expected = np.nanquantile(values, qs, axis=0)
    np.testing.assert_array_equal(nanquantile(values, qs), expected)


def test_hand_computed():
    values = np.array([[1.0, np.nan], [2.0, 5.0], [4.0, np.nan], [np.nan, np.nan]])
    got = nanquantile(values, [0.25, 0.75])
    np.testing.assert_array_equal(got, [[1.5, 5.0], [3.0, 5.0]])  # 1 + 0.5 * (2 - 1); 2 + 0.5 * (4 - 2)
