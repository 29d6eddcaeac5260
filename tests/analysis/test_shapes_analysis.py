"""The report's rankings and graded pairs, recomputed from the logs against straightforward
implementations: effort counts, fresh accuracy over implied pairs, Kendall's tau, the ranking's
log-likelihood, the strength-weighted accuracy and the eval episodes' tau."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pandas as pd
import pytest
from helpers import compose_run, messages

from analysis.metrics import shapes
from analysis.report import results
from analysis.report import write as report_write
from analysis.tables.dataset import load_dir
from pbrl.loop import run

SHAPES = {
    "pairs": ["schedule=fixed_rate"],
    "rank4": ["query.k=4", "schedule=fixed_rate", "schedule.episodes_per_preference=42"],
    "rank3top": ["query.k=3", "query.top=1", "teacher.eps_equal=0.3", "train.ranking_loss=pairwise"],
    "graded": ["teacher=graded", "schedule=fixed_rate"],
}


@pytest.fixture(scope="module")
def shaped(tmp_path_factory):
    root = tmp_path_factory.mktemp("shapes")
    for name, extra in SHAPES.items():
        run(compose_run(["task=copy_memory", "budget.episodes=480", "seed=3", *extra]), root / name)
    return root


def _tau(x, y) -> float:
    """Kendall's tau-b, written out: (concordant - discordant) / sqrt((n0 - ties x)(n0 - ties y))."""
    c = d = tx = ty = 0
    for i, j in itertools.combinations(range(len(x)), 2):
        a, b = np.sign(x[i] - x[j]), np.sign(y[i] - y[j])
        tx += a == 0
        ty += b == 0
        c += a * b > 0
        d += a * b < 0
    n0 = len(x) * (len(x) - 1) / 2
    return (c - d) / math.sqrt((n0 - tx) * (n0 - ty)) if (n0 - tx) * (n0 - ty) > 0 else math.nan


@pytest.mark.slow
def test_effort_and_fresh_ranking_metrics(shaped):
    ds = load_dir(shaped, progress=False, jobs=1)
    res = results.compute(ds)
    gens = res.generations
    last = gens.sort_values("generation").groupby("run").tail(1).set_index("run")
    logs = {name: messages(shaped / name / "log.mcap")[1] for name in SHAPES}
    for name in SHAPES:  # the loader's rankings table: each /ranking message, its lists as tuples
        rows = ds.rankings[ds.rankings["run"] == name]
        logged = logs[name].get("/ranking", [])
        assert len(rows) == len(logged)
        for row, msg in zip(rows.itertuples(index=False), logged):
            assert row.episodes == tuple(msg["episodes"]) and row.order == tuple(msg["order"])
            assert row.groups == tuple(msg["groups"]) and row.label == msg["label"]
            assert np.array_equal(np.asarray(row.predicted, float), np.asarray(msg["predicted"], float))
    assert (
        last.loc["pairs", "preferences"]
        == last.loc["pairs", "equivalents"]
        == last.loc["pairs", "implied_pairs"]
        == len(logs["pairs"]["/preference"])
    )
    n4 = len(logs["rank4"]["/ranking"])
    assert n4 == 480 // 42 and last.loc["rank4", "preferences"] == n4  # fixed rate: one ranking per 42 episodes
    assert (last.loc["rank4", "equivalents"], last.loc["rank4", "implied_pairs"]) == (3 * n4, 6 * n4)
    n3 = len(logs["rank3top"]["/ranking"])
    assert (last.loc["rank3top", "equivalents"], last.loc["rank3top", "implied_pairs"]) == (
        n3,
        2 * n3,
    )  # top 1 of 3: 2 pairs implied

    fresh = shapes.fresh(ds.tables["rankings"]).set_index(["run", "preference"])
    for name in ("rank4", "rank3top"):
        for r in logs[name]["/ranking"]:
            got = fresh.loc[(name, r["preference"])]
            pred, k = np.array(r["predicted"], float), len(r["episodes"])
            rank = np.full(k, 99)
            rank[r["order"]] = r["groups"]
            right = total = 0.0
            for i, j in itertools.combinations(range(k), 2):
                if rank[i] == rank[j]:
                    continue  # a tie, or two unranked episodes
                total += 1
                right += 0.5 if pred[i] == pred[j] else float((pred[i] > pred[j]) == (rank[i] < rank[j]))
            assert got["accuracy"] == pytest.approx(right / total if total else math.nan, nan_ok=True)
            assert got["kendall"] == pytest.approx(_tau(pred, -rank), nan_ok=True)
            if name == "rank4":  # strict full rankings: the Plackett-Luce log-probability by its definition
                left, lp = list(range(k)), 0.0
                for i in r["order"]:
                    lp += pred[i] - math.log(sum(math.exp(pred[j]) for j in left))
                    left.remove(i)
                assert got["log_likelihood"] == pytest.approx(lp, rel=1e-9)


@pytest.mark.slow
def test_weighted_accuracy_and_eval_tau_and_the_report_section(shaped, tmp_path):
    ds = load_dir(shaped, progress=False, jobs=1)
    res = results.compute(ds)
    report_write.write(ds, res, tmp_path, ("png",), 50, 60, False)
    text = (tmp_path / "report.md").read_text()
    assert "## Rankings and graded preferences" in text
    runs = shapes.per_run(ds, res.generations, shapes.fresh(ds.tables["rankings"])).set_index("run")
    prefs = messages(shaped / "graded" / "log.mcap")[1]["/preference"]
    num = den = 0.0
    for p in prefs:
        if p["label"] in ("first", "second"):
            hit = 0.5 if p["prob_first"] == 0.5 else float((p["prob_first"] > 0.5) == (p["label"] == "first"))
            num, den = num + p["grade"] * hit, den + p["grade"]
    assert runs.loc["graded", "weighted_accuracy"] == pytest.approx(num / den)
    assert math.isnan(runs.loc["pairs", "weighted_accuracy"])
    episodes = messages(shaped / "rank4" / "log.mcap")[1]["/episode"]
    taus = []
    for g in range(480 // 32):
        ev = [e for e in episodes if e["generation"] == g and e["role"] == "eval"]
        taus.append(_tau([e["predicted_return"] for e in ev], [e["true_return"] for e in ev]))
    assert len(taus) < 100  # analysis.final: the mean over the last 100 generations, all of them here
    assert runs.loc["rank4", "eval_kendall"] == pytest.approx(np.mean(taus))
    assert set(runs["shape"]) == {
        "pairs 1/14",
        "rankings of 4 (Plackett-Luce) 1/42",
        "rankings of 3, top 1 (implied pairs) early_stopping",
        "graded pairs (3 grades) 1/14",
    }
    for name in ("summary", "reach", "runs", "against_pairs"):
        assert (tmp_path / f"shapes_{name}.csv").stat().st_size > 0
    assert "Against binary pairs" in text


def _rank_sum_p_by_enumeration(a, b) -> float:
    """Every split of the pooled values into groups of len(a) and len(b), counted by hand (no ties here)."""
    pooled = sorted([*a, *b])
    rank = {v: i + 1 for i, v in enumerate(pooled)}
    observed = sum(rank[v] for v in a)
    mean = len(a) * (len(pooled) + 1) / 2
    sums = [sum(c) for c in itertools.combinations(range(1, len(pooled) + 1), len(a))]
    return sum(abs(s - mean) >= abs(observed - mean) for s in sums) / len(sums)


def test_each_richer_shape_is_compared_with_each_binary_pairs_shape_of_its_task():
    finals = {
        ("copy_memory", "pairs 1/14"): [-1.0, -0.9, -0.8, -0.7],
        ("copy_memory", "pairs 1/7"): [-0.65, -0.55, -0.45, -0.35],
        ("copy_memory", "rankings of 4 (Plackett-Luce) 1/42"): [-0.3, -0.2, -0.1, -0.05],
        ("copy_memory", "graded pairs (3 grades) 1/14"): [-0.95, -0.85, -0.75, -0.6],
        ("pendulum_xy", "pairs 1/14"): [-500.0, -400.0],  # no richer shape on this task: no row
    }
    runs = pd.DataFrame(
        [{"task": t, "shape": s, "seed": i, "final": v} for (t, s), vs in finals.items() for i, v in enumerate(vs)]
    )
    table = shapes.against_pairs(runs).set_index(["shape", "against"])
    assert set(table.index) == {
        (s, a)
        for s in ("rankings of 4 (Plackett-Luce) 1/42", "graded pairs (3 grades) 1/14")
        for a in ("pairs 1/14", "pairs 1/7")
    }
    assert set(table["task"]) == {"copy_memory"}
    for (shape, against), row in table.iterrows():
        x, y = finals[("copy_memory", shape)], finals[("copy_memory", against)]
        assert row["effect"] == pytest.approx(sum(x) / 4 - sum(y) / 4)
        assert row["p"] == pytest.approx(_rank_sum_p_by_enumeration(x, y))
        assert row["ci_low"] <= row["effect"] <= row["ci_high"]
        assert row["n"] == "4 vs 4"
    # the rankings beat both on every seed: the largest rank sum, 2 of the 70 splits as far out
    assert table.loc[("rankings of 4 (Plackett-Luce) 1/42", "pairs 1/14"), "p"] == pytest.approx(2 / 70)
    assert table.loc[("rankings of 4 (Plackett-Luce) 1/42", "pairs 1/14"), "verdict"] == "yes"
    # graded below pairs 1/7 on 7 of 8 places (ranks 1, 2, 3, 5 of 8): 4 of 70 splits as far out
    graded_vs_x2 = table.loc[("graded pairs (3 grades) 1/14", "pairs 1/7")]
    assert graded_vs_x2["p"] == pytest.approx(4 / 70) and graded_vs_x2["verdict"] == "not decided (p = 0.057)"
