"""The report's feedback section: variant labels, final returns, accuracies and preferences to a level,
checked against a straightforward computation from the logs' messages."""

from __future__ import annotations

import numpy as np
import pytest

from analysis import feedback
from analysis.load import load_dir
from helpers import compose_run, messages
from pbrl.train import run

RUNS = [("oracle", 0), ("oracle", 1), ("mistake25", 0), ("mistake25", 1)]


@pytest.fixture(scope="module")
def sweep(tmp_path_factory):
    root = tmp_path_factory.mktemp("feedback_sweep")
    for teacher, seed in RUNS:
        run(compose_run(["task=copy_memory", "budget.episodes=320", f"seed={seed}", f"teacher={teacher}"]), root / teacher / f"seed{seed}")
    return root


def test_variants_name_what_differs(sweep):
    var = feedback.variants(load_dir(sweep, progress=False).runs).set_index("run")["variant"].to_dict()
    assert var == {"oracle/seed0": "oracle", "oracle/seed1": "oracle",
                   "mistake25/seed0": "mistake (eps_mistake=0.25)", "mistake25/seed1": "mistake (eps_mistake=0.25)"}  # fmt: skip
    # runs that differ only in the condition (the paper grid) get no section
    same = [r for r in load_dir(sweep, progress=False).runs if r.run.startswith("oracle")]
    assert (feedback.variants(same)["variant"] == "").all()


def test_final_and_accuracies_by_hand(sweep):
    tables = feedback.compute(load_dir(sweep, progress=False))
    final = tables["final"].set_index("variant")
    for variant, teacher in (("oracle", "oracle"), ("mistake (eps_mistake=0.25)", "mistake25")):
        finals, acc_given, acc_oracle, agree = [], [], [], []
        for seed in (0, 1):
            _, log = messages(sweep / teacher / f"seed{seed}" / "log.mcap")
            gens = [g["mean_best8"] for g in log["/generation"]]  # 10 generations: the last 10 % is the last one
            finals.append(gens[-1])
            prefs = log["/preference"]
            hit = lambda p, label: (p["prob_first"] > 0.5) == (label == "first")  # noqa: E731 (no ties, no p = 0.5 here)
            acc_given.append(np.mean([hit(p, p["label"]) for p in prefs]))
            acc_oracle.append(np.mean([hit(p, p["oracle_label"]) for p in prefs]))
            agree.append(np.mean([p["label"] == p["oracle_label"] for p in prefs]))
        row = final.loc[variant]
        assert row["runs"] == 2 and row["final_mean"] == pytest.approx(np.mean(finals))
        assert row["final_sd"] == pytest.approx(np.std(finals, ddof=1))
        assert row["accuracy_given"] == pytest.approx(np.mean(acc_given))
        assert row["accuracy_oracle"] == pytest.approx(np.mean(acc_oracle))
        assert row["teacher_agreement"] == pytest.approx(np.mean(agree))
    assert final.loc["oracle", "teacher_agreement"] == 1.0 and final.loc["mistake (eps_mistake=0.25)", "teacher_agreement"] < 1.0


def test_preferences_to_a_level(sweep):
    ds = load_dir(sweep, progress=False)
    tables = feedback.compute(ds, levels={"copy_memory": -2.4})
    reach = tables["reach"].set_index("variant")
    for variant, teacher in (("oracle", "oracle"), ("mistake (eps_mistake=0.25)", "mistake25")):
        prefs = []
        for seed in (0, 1):
            _, log = messages(sweep / teacher / f"seed{seed}" / "log.mcap")
            m = np.array([g["mean_best8"] for g in log["/generation"]])
            smoothed = np.array([m[max(0, i - 9) : i + 1].mean() for i in range(len(m))])  # rolling mean over 10
            at = np.flatnonzero(smoothed >= -2.4)
            if len(at):
                prefs.append(int(log["/generation"][at[0]]["preferences"]))
        assert reach.loc[variant, "reached"] == len(prefs)
        if prefs:
            assert reach.loc[variant, "preferences_mean"] == pytest.approx(np.mean(prefs))
