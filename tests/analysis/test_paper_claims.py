"""The paper-vs-pbrl table on hand-made metric tables whose verdicts are known."""

import numpy as np
import pandas as pd
import pytest

from analysis.metrics import claims as paper_claims


def _gens(task, condition, seed, values):
    return pd.DataFrame(
        {
            "run": f"{task}/{condition}/{seed}",
            "task": task,
            "condition": condition,
            "seed": seed,
            "generation": np.arange(len(values)),
            "mean_best8": values,
        }
    )


def test_final_is_the_mean_of_the_last_generations_then_seeds():
    g = pd.concat(
        [
            _gens("copy_memory", "true_return", 0, [-5.0] * 100 + [-0.1] * 100),
            _gens("copy_memory", "true_return", 1, [-5.0] * 100 + [-0.3] * 100),
        ]
    )
    f = paper_claims.final_returns(g)
    np.testing.assert_allclose(sorted(f["final"]), [-0.3, -0.1])


SEEDS = 6  # the fewest seeds with which a one-sample (signed-rank) test can reach p < 0.05: 2 / 64


def _grid(n=300, seeds=SEEDS):
    frames = []
    for seed in range(seeds):
        e = 1e-3 * seed  # distinct runs, no ties
        frames += [
            _gens("copy_memory", "true_return", seed, np.full(n, -0.14 + e)),  # -0.02 per step: holds
            _gens("copy_memory", "return_model", seed, np.linspace(-3, -0.5, n) + e),  # gap shrinks: holds
            _gens("copy_memory", "reward_model", seed, np.full(n, -1.0 + e)),  # at the local optimum
            _gens("copy_memory", "no_memory", seed, np.full(n, -1.3 + e)),  # under the -1.25 bound
        ]
    return pd.concat(frames, ignore_index=True)


def _claims(g, summary=None, calib=None):
    summary = (
        pd.DataFrame(
            {
                "task": "copy_memory",
                "condition": "return_model",
                "episodes": [1400] * SEEDS,
                "preferences": [100] * SEEDS,
                "preference_rate": 14.0 + 0.01 * np.arange(SEEDS),
            }
        )
        if summary is None
        else summary
    )
    calib = (
        pd.DataFrame(
            {
                "task": "copy_memory",
                "condition": "return_model",
                "runs": SEEDS,
                "n": [10, 30],
                "confidence": [0.6, 0.9],
                "accuracy": [0.6, 0.7],
            }
        )
        if calib is None
        else calib
    )  # ECE = 30 * 0.2 / 40 = 0.15
    episodes = pd.DataFrame(columns=["task", "role", "condition", "run", "generation", "true_return"])
    t1 = [
        dict(
            task="copy_memory", variant="return_model", params="441", receptive_field_table1="19", receptive_field="37"
        )
    ]
    return paper_claims.claims(episodes, summary, g, calib, t1).set_index("claim")


def test_verdicts_follow_the_numbers():
    c = _claims(_grid())
    assert sorted(c.reset_index().columns) == sorted(paper_claims.COLUMNS)
    v = c["verdict"]
    assert v["copy_memory: final ordering of the conditions"] == "yes"
    assert c.loc["copy_memory: final ordering of the conditions", "p"] == pytest.approx(2 / 924)  # C(12, 6) splits
    assert v["copy_memory: reward model with memory beats memoryless with true return"] == "yes"
    assert v["copy_memory: return model noticeably worse, closes the gap after some time"] == "yes"
    assert v["copy_memory true_return: 'an average reward of ca. -0.03' (optimum 0)"] == "yes"
    assert v["copy_memory return_model: 'an average reward of ca. -0.03' (optimum 0)"] == "no"
    assert v["copy_memory return_model: one preference per 13-15 episodes"] == "yes"
    row = c.loc["copy_memory return_model: 'far from calibrated' (figure 3)"]
    assert row["verdict"] == "yes" and "0.150" in row["pbrl"] and row["effect"] == pytest.approx(0.15)
    assert v["copy_memory return_model: parameters, receptive field"] == "yes"
    assert v["pendulum_xy: final ordering of the conditions"] == "n/a"  # no runs: never guessed


def test_each_row_carries_its_statistics():
    c = _claims(_grid())
    row = c.loc["copy_memory: memory matters (true return, H vs H = 1)"]
    assert row["n"] == f"{SEEDS} vs {SEEDS}"
    assert row["effect"] == pytest.approx(1.16)  # -0.14 - (-1.3), the same offsets on both sides
    assert row["ci_low"] <= row["effect"] <= row["ci_high"] and row["p"] == pytest.approx(2 / 924)
    fn15 = c.loc["copy_memory reward model: stuck at the local optimum -1 (1/2 in the second half)"]
    assert fn15["verdict"] == "yes" and fn15["p"] == pytest.approx(2 / 64)  # inside -1 ± 0.25, tested at -0.75


def test_a_claim_that_holds_only_on_means_says_so():
    c = _claims(_grid(seeds=2).query("seed < 2"))
    assert c.loc["copy_memory: memory matters (true return, H vs H = 1)", "verdict"] == "holds on means (p = 0.33)"


def _model_gens(task, condition, seed, accuracy, loss, queries, n=100):
    g = _gens(task, condition, seed, np.full(n, -1.0))
    return g.assign(accuracy=accuracy, loss=loss, queries=queries, episodes=32 * (np.arange(n) + 1))


def test_the_training_metrics_and_the_rate_are_tested_early_against_late():
    frames = []
    for seed in range(SEEDS):
        e = 1e-4 * seed
        flat = np.full(100, 0.8 + e)  # constant accuracy: within ±10 %
        falling = np.linspace(0.6, 0.2, 100) + e  # the loss drops by two thirds
        asks = np.where(np.arange(100) < 50, 2, 4)  # 16 episodes per preference early, 8 late
        frames.append(_model_gens("copy_memory", "return_model", seed, flat, falling, asks))
    c = _claims(pd.concat(frames, ignore_index=True))
    acc = c.loc["copy_memory return_model: fresh accuracy almost constant while training"]
    assert acc["verdict"] == "yes" and acc["effect"] == pytest.approx(0.0) and acc["n"] == f"{SEEDS} runs, paired"
    loss = c.loc["copy_memory return_model: training loss almost constant while training"]
    early, late = np.linspace(0.6, 0.2, 100)[:10].mean(), np.linspace(0.6, 0.2, 100)[90:].mean()
    assert loss["effect"] == pytest.approx(late - early, abs=1e-3) and loss["verdict"] == "no"
    rate = c.loc["copy_memory return_model: nearly constant preference rate"]
    assert rate["effect"] == pytest.approx(8 - 16) and rate["verdict"] == "no"
    assert c.loc["pendulum_xy reward_model: nearly constant preference rate", "verdict"] == "n/a"


def _finals_grid(task, finals_by_condition):
    return pd.concat(
        [
            _gens(task, cond, seed, np.full(10, value))
            for cond, values in finals_by_condition.items()
            for seed, value in enumerate(values)
        ],
        ignore_index=True,
    )


def test_two_reward_model_outliers_are_counted_against_the_return_models_median():
    rm = [-300.0, -310, -320, -330, -340, -710]  # median -325, worst -710
    rw = [-305.0, -321, -700, -715, -720, -730]  # two at or above the median; three at or above the worst
    g = _finals_grid("pendulum_xy", {"return_model": rm, "reward_model": rw})
    row = _claims(g).loc["pendulum_xy: two reward-model runs converge to the return model's level"]
    assert row["effect"] == 2 and row["verdict"] == "yes" and row["n"] == "6 vs 6"
    assert "2 of 6" in row["pbrl"] and "3 at or above its worst" in row["pbrl"]
    from analysis.metrics.stats import rank_sum_p

    assert row["p"] == pytest.approx(rank_sum_p([-305.0, -321], rm))


def test_section_5_4_compares_the_tasks():
    g = pd.concat(
        [
            _finals_grid("copy_memory", {"true_return": [-0.1] * 4, "return_model": [-0.3, -0.31, -0.32, -0.33]}),
            _finals_grid("pendulum_xy", {"true_return": [-300.0] * 4, "return_model": [-330.0, -331, -332, -333]}),
        ],
        ignore_index=True,
    )
    summary = pd.DataFrame(
        {
            "task": ["copy_memory"] * 4 + ["pendulum_xy"] * 4,
            "condition": "return_model",
            "episodes": 1400,
            "preferences": 100,
            "preference_rate": 14.0,
            "accuracy": [0.80, 0.81, 0.82, 0.83, 0.90, 0.91, 0.92, 0.93],
            "loss": [0.30, 0.31, 0.32, 0.33, 0.20, 0.21, 0.22, 0.23],
        }
    )
    c = _claims(g, summary=summary)
    acc = c.loc["return model: higher accuracy in pendulum_xy than in copy_memory"]
    assert acc["effect"] == pytest.approx(0.1) and acc["p"] == pytest.approx(2 / 70) and acc["verdict"] == "yes"
    assert c.loc["return model: lower training loss in pendulum_xy than in copy_memory", "verdict"] == "yes"
    rel = c.loc["the true return's advantage over the return model is smaller in pendulum_xy"]
    copy_gap, pendulum_gap = (-0.1 + 0.315) / 0.1, (-300 + 331.5) / 300
    assert rel["effect"] == pytest.approx(copy_gap - pendulum_gap) and rel["verdict"] == "yes"
    assert rel["ci_low"] <= rel["effect"] <= rel["ci_high"]


def test_claims_need_both_tasks_with_each_condition_as_one_group():
    ident = pd.DataFrame(
        [{"task": t, "condition": c, "group": c} for t in paper_claims.TASKS for c in paper_claims.CONDITIONS]
    )
    assert paper_claims.missing(ident) == []
    one_run = ident.iloc[:1]
    assert len(paper_claims.missing(one_run)) == 7 and "pendulum_xy / no_memory: no runs" in paper_claims.missing(
        one_run
    )
    mixed = pd.concat(
        [
            ident,
            pd.DataFrame(
                [{"task": "copy_memory", "condition": "return_model", "group": "return_model · teacher.name=mistake"}]
            ),
        ]
    )
    assert paper_claims.missing(mixed) == [
        "copy_memory / return_model: 2 settings (return_model; return_model · teacher.name=mistake), the claims need one"
    ]
