"""The report's feedback section: variant labels, final returns, accuracies and preferences to a level,
checked against a straightforward computation from the logs' messages."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from helpers import compose_run, messages

from analysis.metrics import settings as feedback
from analysis.tables.dataset import group_runs, load_dir
from pbrl.loop import run

RUNS = [("oracle", 0), ("oracle", 1), ("mistake25", 0), ("mistake25", 1)]


@pytest.fixture(scope="module")
def sweep(tmp_path_factory):
    root = tmp_path_factory.mktemp("feedback_sweep")
    for teacher, seed in RUNS:
        run(
            compose_run(["task=copy_memory", "budget.episodes=320", f"seed={seed}", f"teacher={teacher}"]),
            root / teacher / f"seed{seed}",
        )
    return root


ORACLE = "return_model · teacher.eps_mistake=0.0, teacher.name=oracle"
MISTAKE = "return_model · teacher.eps_mistake=0.25, teacher.name=mistake"


def test_variants_name_what_differs(sweep):
    ds = load_dir(sweep, progress=False)
    var = feedback.variants(ds.identity).set_index("run")["variant"].to_dict()
    assert var == {
        "oracle/seed0": ORACLE,
        "oracle/seed1": ORACLE,
        "mistake25/seed0": MISTAKE,
        "mistake25/seed1": MISTAKE,
    }
    # runs that differ only in the seed are one group, the condition's, and get no section
    same = [r for r in ds.runs if r.run.startswith("oracle")]
    group_runs(same)
    assert {r.group for r in same} == {"return_model"}
    assert feedback.variants(pd.DataFrame([r.identity for r in same])).empty


def test_final_and_accuracies_by_hand(sweep):
    tables = feedback.compute(load_dir(sweep, progress=False))
    final = tables["final"].set_index("variant")
    for variant, teacher in ((ORACLE, "oracle"), (MISTAKE, "mistake25")):
        finals, acc_given, acc_oracle, agree = [], [], [], []
        for seed in (0, 1):
            _, log = messages(sweep / teacher / f"seed{seed}" / "log.mcap")
            gens = [g["mean_best8"] for g in log["/generation"]]  # 10 generations, all within the final's last 100
            finals.append(np.mean(gens))
            prefs = log["/preference"]
            hit = lambda p, label: (p["prob_first"] > 0.5) == (label == "first")
            acc_given.append(np.mean([hit(p, p["label"]) for p in prefs]))
            acc_oracle.append(np.mean([hit(p, p["oracle_label"]) for p in prefs]))
            agree.append(np.mean([p["label"] == p["oracle_label"] for p in prefs]))
        row = final.loc[variant]
        assert row["runs"] == 2 and row["final_mean"] == pytest.approx(np.mean(finals))
        assert row["final_sd"] == pytest.approx(np.std(finals, ddof=1))
        assert row["accuracy_given"] == pytest.approx(np.mean(acc_given))
        assert row["accuracy_oracle"] == pytest.approx(np.mean(acc_oracle))
        assert row["teacher_agreement"] == pytest.approx(np.mean(agree))
    assert final.loc[ORACLE, "teacher_agreement"] == 1.0 and final.loc[MISTAKE, "teacher_agreement"] < 1.0


def test_preferences_to_a_level(sweep):
    ds = load_dir(sweep, progress=False)
    tables = feedback.compute(ds, levels={"copy_memory": -2.4})
    reach = tables["reach"].set_index("variant")
    for variant, teacher in ((ORACLE, "oracle"), (MISTAKE, "mistake25")):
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
