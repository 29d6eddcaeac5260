"""analysis.stuck's stuck_at and analysis.calibration_trained against hand computations."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest
from helpers import compose_run

from analysis.metrics import stuck
from analysis.metrics import trained_calibration as calibration_trained
from analysis.tables.load import load_run
from pbrl.job import artifacts
from pbrl.loop import run


def test_stuck_at_is_the_last_rise():
    best8 = pd.Series([-3.0] * 5 + [-2.0] * 5 + [-1.0] * 10)  # rises at generations 5 and 10, flat after
    assert stuck.stuck_at(best8, rise=0.05, smooth=1) == 10
    assert stuck.stuck_at(pd.Series([-1.0] * 8), smooth=1) == 0


def test_expected_calibration_error_by_hand():
    bins = pd.DataFrame({"n": [10, 30], "confidence": [0.6, 0.9], "accuracy": [0.5, 1.0]})
    assert calibration_trained.expected_calibration_error(bins) == pytest.approx((10 * 0.1 + 30 * 0.1) / 40)


@pytest.mark.slow
def test_trained_pairs_are_predicted_by_the_next_checkpoints_model(tmp_path):
    run(compose_run(["task=copy_memory", "budget.episodes=192", "seed=2", "checkpoint.every=2"]), tmp_path / "r")
    path = tmp_path / "r" / "log.mcap"
    r = load_run(path, arrays=True)
    got = calibration_trained.trained_predictions(path, r)
    prefs = r.tables["preferences"][r.tables["preferences"]["label"] != "skip"]
    assert len(got) == len(prefs) and artifacts.generations(path) == [1, 3, 5]
    ep = r.tables["episodes"].set_index("episode")
    for _, q in got.iterrows():  # by hand: the checkpoint after the query's generation, features written out
        g = [c for c in (1, 3, 5) if c >= q["generation"]][0]
        model = artifacts.load_model(path, g)
        side = []
        for e in (q["episode_a"], q["episode_b"]):
            row = ep.loc[e]
            x = np.concatenate(
                [
                    np.vstack([row["observations"], row["final_observation"][None]]),
                    np.vstack([np.zeros((1, 1)), row["actions"]]),
                ],
                axis=1,
            )[None].astype(np.float32)
            side.append(float(artifacts.predict_returns(model, x)[0]))
        assert q["prob_first"] == pytest.approx(1 / (1 + math.exp(side[1] - side[0])), rel=1e-6)


def test_rank_sum_p_by_hand():
    from analysis.metrics.stats import rank_sum_p

    assert rank_sum_p([1, 2], [3, 4]) == pytest.approx(2 / 6)  # the most extreme of C(4, 2) = 6 splits, both tails
    assert rank_sum_p([1, 2, 3], [4, 5, 6]) == pytest.approx(2 / 20)
    assert rank_sum_p([1, 4], [2, 3]) == pytest.approx(1.0)  # rank sum 5 = its mean
    assert rank_sum_p([1, 1], [1, 1]) == pytest.approx(1.0)  # all tied
