"""analysis.metrics: recomputed from raw records, the metrics equal what the run logged live;
calibration bins, pooled means and curve alignment on hand-built examples."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from analysis.metrics import paper as metrics
from analysis.tables.dataset import load_dir


@pytest.fixture(scope="module")
def ds(runs_dir):
    return load_dir(runs_dir, progress=False)


@pytest.fixture(scope="module")
def gens(ds):
    return metrics.per_generation(ds.episodes, ds.preferences, ds.models)


def test_per_generation_equals_the_logged_generation_topic(ds, gens):
    logged = ds.generations.set_index(["run", "generation"]).sort_index()
    mine = gens.set_index(["run", "generation"]).sort_index()
    assert mine.index.equals(logged.index)
    assert (mine["episodes"] == logged["episodes"]).all()
    assert (mine["preferences"] == logged["preferences"]).all()
    assert (mine["eval_episodes"] == logged["eval_episodes"]).all()
    # the mean of the same 8 float64 returns; allow only rounding of the summation order
    np.testing.assert_allclose(mine["mean_best8"], logged["mean_best8"], rtol=1e-12, atol=0)
    assert logged["mean_best8"].nunique() > 10  # not a trivially constant column


def test_accuracy_and_loss_equal_the_logged_model_rounds(ds, gens):
    logged = ds.models.set_index(["run", "generation"]).sort_index()
    mine = gens.set_index(["run", "generation"]).loc[logged.index]
    assert len(logged) > 50
    acc, fresh = mine["accuracy"].to_numpy(), logged["fresh_accuracy"].to_numpy()
    assert np.array_equal(acc, fresh, equal_nan=True)
    assert (mine["queries"] == logged["queries"]).all()
    assert np.array_equal(mine["loss"].to_numpy(), logged["loss"].to_numpy(), equal_nan=True)
    np.testing.assert_allclose(mine["error_rate"], 1 - mine["accuracy"])
    assert 0 < np.nanmean(acc) < 1
    # conditions without a model have no accuracy, loss or preference rate
    free = gens[gens["condition"].isin(["true_return", "no_memory"])]
    assert len(free) and free[["accuracy", "loss", "preference_rate"]].isna().all().all()
    assert (free["preferences"] == 0).all()


def test_outcomes_follow_the_bradley_terry_rule():
    prefs = pd.DataFrame(
        {
            "run": "r",
            "label": ["first", "second", "first", "tie", "second", "first"],
            "prob_first": [0.9, 0.9, 0.5, 0.7, 0.2, 0.3],
        }
    )
    out = metrics.outcomes(prefs)
    assert out["target"].tolist() == [1.0, 0.0, 1.0, 0.5, 0.0, 1.0]
    assert np.array_equal(out["correct"].to_numpy(), [1.0, 0.0, 0.5, np.nan, 1.0, 0.0], equal_nan=True)
    np.testing.assert_allclose(out["confidence"], [0.9, 0.9, 0.5, 0.7, 0.8, 0.7])


def test_equal_count_bins_hand_built():
    # 10 predictions, shuffled; 5 bins of 2 by ascending confidence; one tie (NaN) dropped
    conf = np.array([0.95, 0.55, 0.75, 0.65, 0.85, 0.5, 0.6, 0.9, 0.7, 0.8, 0.99])
    hit = np.array([1.0, 0.0, 1.0, 0.0, 1.0, 0.5, 1.0, 1.0, 0.0, 1.0, np.nan])
    b = metrics.equal_count_bins(conf, hit, bins=5)
    assert b["n"].tolist() == [2, 2, 2, 2, 2]
    np.testing.assert_allclose(b["confidence"], [0.525, 0.625, 0.725, 0.825, 0.925])
    np.testing.assert_allclose(b["accuracy"], [0.25, 0.5, 0.5, 1.0, 1.0])
    np.testing.assert_allclose(b["confidence_min"], [0.5, 0.6, 0.7, 0.8, 0.9])
    # unequal division: sizes differ by at most one; fewer predictions than bins: one per bin
    assert metrics.equal_count_bins(np.linspace(0.5, 1, 42), np.ones(42), 4)["n"].tolist() == [11, 11, 10, 10]
    assert metrics.equal_count_bins([0.6, 0.7], [1.0, 0.0], 20)["n"].tolist() == [1, 1]


def test_calibration_accumulates_all_runs_of_a_group(ds):
    cal = metrics.calibration(ds.preferences, bins=20)
    out = metrics.outcomes(ds.preferences)
    for (task, label), group in cal.groupby(["task", "group"]):
        mine = out[(out["task"] == task) & (out["group"] == label)]
        counted = mine["correct"].notna().sum()
        assert group["n"].sum() == counted and len(group) == min(20, counted)
        assert group["n"].max() - group["n"].min() <= 1
        assert group["runs"].iloc[0] == mine["run"].nunique()
        assert group["confidence"].is_monotonic_increasing
        # weighted by bin size, the bins give back the overall accuracy
        assert np.isclose((group["accuracy"] * group["n"]).sum() / counted, mine["correct"].mean())
    # copy_memory's two return-model runs differ in budget.episodes: two groups of one run each, never pooled
    rm = cal[cal["condition"] == "return_model"].groupby(["task", "group"])["runs"].first()
    assert rm.to_dict() == {
        ("copy_memory", "return_model · budget.episodes=480"): 1,
        ("copy_memory", "return_model · budget.episodes=640"): 1,
        ("pendulum_xy", "return_model"): 1,
    }
    rw = cal[cal["condition"] == "reward_model"].groupby(["task", "group"])["runs"].first()
    assert rw.to_dict() == {
        ("copy_memory", "reward_model"): 2,
        ("pendulum_xy", "reward_model"): 1,
    }  # two seeds of one setting


def test_model_metrics_pool_records_and_take_iqr_between_runs():
    prefs = pd.DataFrame(
        {
            "task": "t",
            "condition": "c",
            "group": "c",
            "run": ["a"] * 4 + ["b"] * 2 + ["c"] * 2,
            "seed": [0] * 4 + [1] * 2 + [2] * 2,
            "label": ["first"] * 8,
            "prob_first": [0.9, 0.9, 0.9, 0.1, 0.1, 0.1, 0.9, 0.1],
        }
    )
    models = pd.DataFrame(
        {
            "task": "t",
            "condition": "c",
            "group": "c",
            "run": ["a", "a", "b", "c"],
            "seed": [0, 0, 1, 2],
            "loss": [1.0, 3.0, 4.0, 6.0],
        }
    )
    m = metrics.model_metrics(prefs, models).set_index("metric")
    # error rate pooled: 4 wrong of 8; per run 0.25, 1.0, 0.5 -> quartiles of those three
    assert m.loc["error_rate", "mean"] == 0.5 and m.loc["error_rate", "records"] == 8
    assert m.loc["error_rate", "q25"] == pytest.approx(np.quantile([0.25, 1.0, 0.5], 0.25))
    assert m.loc["error_rate", "q75"] == pytest.approx(np.quantile([0.25, 1.0, 0.5], 0.75))
    # loss pooled over rounds: 14 / 4; per run means 2, 4, 6
    assert m.loc["loss", "mean"] == 3.5 and m.loc["loss", "q25"] == 3.0 and m.loc["loss", "q75"] == 5.0
    assert (m["runs"] == 3).all()


def test_curves_align_runs_of_different_lengths_and_grids():
    gens = pd.DataFrame(
        {
            "task": "t",
            "condition": "c",
            "group": "c",
            "run": ["a"] * 3 + ["b"] * 5,
            "seed": [0] * 3 + [1] * 5,
            "episodes": [32, 64, 96, 16, 32, 48, 64, 80],
            "mean_best8": [1.0, 2.0, 3.0, 10.0, 20.0, 30.0, 40.0, 50.0],
        }
    )
    c = metrics.curves(gens).set_index("episodes")
    assert c.index.tolist() == [16, 32, 48, 64, 80, 96]
    assert c["runs"].tolist() == [1, 2, 2, 2, 2, 1]  # a starts at 32, b ends at 80
    assert c.loc[48, "mean"] == pytest.approx((1.5 + 30.0) / 2)  # a interpolated halfway
    assert c.loc[16, "mean"] == 10.0 and c.loc[96, "mean"] == 3.0
    assert c.loc[32, "q25"] == pytest.approx(1.0 + 0.25 * 19) and c.loc[32, "q75"] == pytest.approx(1.0 + 0.75 * 19)


def test_spread_is_between_seeds_only():
    """Two runs of one seed (a copied log) are one seed: averaged first, so they make no band."""
    gens = pd.DataFrame(
        {
            "task": "t",
            "condition": "c",
            "group": "c",
            "run": ["a", "a", "copy", "copy", "b", "b"],
            "seed": [0, 0, 0, 0, 1, 1],
            "episodes": [32, 64] * 3,
            "mean_best8": [1.0, 2.0, 3.0, 4.0, 10.0, 20.0],
        }
    )
    c = metrics.curves(gens).set_index("episodes")
    assert c["runs"].tolist() == [2, 2]  # seeds, not runs
    assert c.loc[32, "mean"] == pytest.approx((2.0 + 10.0) / 2)  # seed 0 = mean(1, 3)
    assert c.loc[32, "q25"] == pytest.approx(2.0 + 0.25 * 8)
    one_seed = metrics.curves(gens[gens["seed"] == 0]).set_index("episodes")
    assert (one_seed["q25"] == one_seed["q75"]).all()  # a seed's two copies never look like two seeds


def test_preference_rate_over_the_run_and_over_time(ds, gens):
    rate = metrics.preference_rate(gens, window=5)
    logged_last = ds.generations.sort_values("generation").groupby("run").tail(1).set_index("run")
    model_runs = set(ds.models["run"])
    assert set(rate["run"]) == model_runs
    summary = metrics.run_summary(gens, ds.preferences, ds.models).set_index("run")
    for run in model_runs:
        r = rate[rate["run"] == run].sort_values("generation")
        last = logged_last.loc[run]
        assert r["rate_cumulative"].iloc[-1] == pytest.approx(last["episodes"] / last["preferences"])
        assert summary.loc[run, "preference_rate"] == pytest.approx(last["episodes"] / last["preferences"])
        # the window rate: episodes over preferences of the last 5 generations (from the start in the first 5)
        before = r.iloc[-6] if len(r) > 5 else {"episodes": 0, "preferences": 0}
        d_ep, d_pref = r["episodes"].iloc[-1] - before["episodes"], r["preferences"].iloc[-1] - before["preferences"]
        assert r["rate_window"].iloc[-1] == pytest.approx(d_ep / d_pref)
        assert r["rate_window"].iloc[2] == pytest.approx(r["episodes"].iloc[2] / r["preferences"].iloc[2])
    assert summary.loc["copy_memory/true_return/seed1", "preferences"] == 0
    assert np.isnan(summary.loc["copy_memory/true_return/seed1", "preference_rate"])
