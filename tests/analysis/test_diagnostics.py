"""Held-out diagnostics: rank correlation and smoothing against hand computations."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from analysis.metrics import heldout as diagnostics


def _evals(pred, true, generation=0, run="r"):
    n = len(pred)
    return pd.DataFrame(
        {
            "run": run,
            "task": "copy_memory",
            "condition": "return_model",
            "group": "return_model",
            "seed": 0,
            "generation": generation,
            "episode": np.arange(n),
            "role": "eval",
            "predicted_return": pred,
            "true_return": true,
        }
    )


def test_rank_correlation_by_hand():
    # ranks: predicted 1 2 3 4, true 2 1 4 3 -> d = (-1, 1, -1, 1), rho = 1 - 6 * 4 / (4 * 15) = 0.6
    eps = pd.concat(
        [
            _evals([0.1, 0.2, 0.3, 0.4], [-2.0, -3.0, -0.5, -1.0], 0),
            _evals([5.0, 5.0, 1.0, 2.0], [1.0, 1.0, 3.0, 2.0], 1),  # ties: mean ranks; a perfect inversion
            _evals([1.0, 1.0, 1.0, 1.0], [1.0, 2.0, 3.0, 4.0], 2),  # a constant prediction: undefined
        ],
        ignore_index=True,
    )
    gens = pd.DataFrame({"run": "r", "generation": [0, 1, 2], "episodes": [32, 64, 96]})
    rho = diagnostics.rank_correlation(eps, gens)
    assert rho["rank_correlation"].iloc[0] == pytest.approx(0.6)
    assert rho["rank_correlation"].iloc[1] == pytest.approx(-1.0)
    assert np.isnan(rho["rank_correlation"].iloc[2])
    assert rho["episodes"].tolist() == [32, 64, 96]


def test_rank_correlation_matches_scipy():
    stats = pytest.importorskip("scipy.stats")
    rng = np.random.default_rng(0)
    pred, true = rng.normal(size=8), rng.normal(size=8)
    rho = diagnostics.rank_correlation(
        _evals(pred, true), pd.DataFrame({"run": ["r"], "generation": [0], "episodes": [32]})
    )
    assert rho["rank_correlation"].iloc[0] == pytest.approx(stats.spearmanr(pred, true)[0])


def test_nan_predictions_are_left_out_and_the_scatter_is_the_last_generation():
    eps = pd.concat(
        [
            _evals([np.nan] * 3, [1.0, 2.0, 3.0], 0),
            _evals([1.0, 2.0, 3.0], [1.0, 2.0, 3.0], 1),
            _evals([1.0, 2.0, 3.0], [1.0, 2.0, 3.0], 2),
        ],
        ignore_index=True,
    )
    assert len(diagnostics.eval_predictions(eps)) == 6
    assert set(diagnostics.eval_scatter(eps)["generation"]) == {2}


def test_smooth_is_a_per_run_trailing_mean():
    frame = pd.DataFrame(
        {"run": ["a"] * 4 + ["b"] * 2, "generation": [0, 1, 2, 3, 0, 1], "loss": [1.0, 2.0, 3.0, 4.0, 10.0, np.nan]}
    )
    out = diagnostics.smooth(frame, ["loss"], 2)
    assert out["loss"].tolist()[:4] == [1.0, 1.5, 2.5, 3.5]
    assert out["loss"].tolist()[4:] == [10.0, 10.0]  # NaN skipped, the run's own values only
    assert diagnostics.smooth(frame, ["loss"], 1) is frame
