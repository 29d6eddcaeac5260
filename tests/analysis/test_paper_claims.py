"""The paper-vs-pbrl table on hand-made metric tables whose verdicts are known."""

import numpy as np
import pandas as pd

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


def test_verdicts_follow_the_numbers():
    n = 300
    frames = []
    for seed in range(2):
        frames += [
            _gens("copy_memory", "true_return", seed, np.full(n, -0.14)),  # -0.02 per step: holds
            _gens("copy_memory", "return_model", seed, np.linspace(-3, -0.5, n)),  # gap shrinks: holds
            _gens("copy_memory", "reward_model", seed, np.full(n, -1.0)),  # at the local optimum
            _gens("copy_memory", "no_memory", seed, np.full(n, -1.3)),  # under the -1.25 bound
        ]
    g = pd.concat(frames, ignore_index=True)
    summary = pd.DataFrame(
        {
            "task": "copy_memory",
            "condition": "return_model",
            "episodes": [1400, 1400],
            "preferences": [100, 100],
            "preference_rate": [14.0, 14.0],
        }
    )
    calib = pd.DataFrame(
        {
            "task": "copy_memory",
            "condition": "return_model",
            "n": [10, 30],
            "confidence": [0.6, 0.9],
            "accuracy": [0.6, 0.7],
        }
    )  # ECE = 30 * 0.2 / 40 = 0.15
    episodes = pd.DataFrame(columns=["task", "role", "condition", "run", "generation", "true_return"])
    t1 = [
        dict(
            task="copy_memory", variant="return_model", params="441", receptive_field_table1="19", receptive_field="37"
        )
    ]
    c = paper_claims.claims(episodes, summary, g, calib, t1).set_index("claim")
    assert c.loc["copy_memory: final ordering of the conditions", "holds"] == "yes"
    assert c.loc["copy_memory: reward model with memory beats memoryless with true return", "holds"] == "yes"
    assert c.loc["copy_memory: return model noticeably worse, closes the gap after some time", "holds"] == "yes"
    assert c.loc["copy_memory true_return: 'an average reward of ca. -0.03' (optimum 0)", "holds"] == "yes"
    assert c.loc["copy_memory return_model: 'an average reward of ca. -0.03' (optimum 0)", "holds"] == "no"
    assert c.loc["copy_memory return_model: one preference per 13-15 episodes", "holds"] == "yes"
    row = c.loc["copy_memory return_model: 'far from calibrated' (figure 3)"]
    assert row["holds"] == "yes" and "0.150" in row["pbrl"]
    assert c.loc["copy_memory return_model: parameters, receptive field", "holds"] == "yes"
    assert c.loc["pendulum_xy: final ordering of the conditions", "holds"] == "n/a"  # no runs: never guessed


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
