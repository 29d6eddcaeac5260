"""Runs with rankings and graded pairs: the same seed gives the same log, a killed run resumes to
it, and the log says what each ranking was."""

from __future__ import annotations

import math

import numpy as np
import pytest
from helpers import Killed, compose_run, die_at_generation, messages

from pbrl.loop import run

BASE = ["task=copy_memory", "budget.episodes=320", "seed=4", "checkpoint.every=3"]  # 10 generations
SHAPES = {
    "rank4-stochastic-equal-top": [
        "query.k=4",
        "query.top=2",
        "teacher=stochastic",
        "teacher.eps_equal=0.3",
        "teacher.eps_mistake=0.1",
    ],
    "rank3-pairwise-entropy": [
        "query.k=3",
        "train.ranking_loss=pairwise",
        "model.ensemble=2",
        "query=entropy",
        "query.candidates=300",
        "model.dropout=0.1",
    ],
    "rank4-disagreement-fixed": [
        "query.k=4",
        "model.ensemble=2",
        "query=disagreement",
        "query.candidates=200",
        "schedule=fixed_rate",
        "schedule.episodes_per_preference=20",
    ],
    "graded-stochastic": ["teacher=graded", "teacher.beta=2.0", "model.ensemble=2"],
}


@pytest.mark.slow
@pytest.mark.parametrize("extra", list(SHAPES.values()), ids=list(SHAPES))
def test_same_seed_same_log_and_kill_resume_gives_it_again(tmp_path, monkeypatch, extra):
    cfg = compose_run([*BASE, *extra])
    run(cfg, tmp_path / "a")
    run(compose_run([*BASE, *extra]), tmp_path / "b")
    _, a = messages(tmp_path / "a" / "log.mcap")
    _, b = messages(tmp_path / "b" / "log.mcap")
    assert a == b and len(a.get("/ranking", a.get("/preference"))) > 10

    die_at_generation(monkeypatch, 7)
    with pytest.raises(Killed):
        run(cfg, tmp_path / "c")
    monkeypatch.undo()
    assert run(cfg, tmp_path / "c").resumed_from == 6
    _, c = messages(tmp_path / "c" / "log.mcap")
    assert c == a


@pytest.mark.slow
def test_what_the_log_says_about_each_ranking(tmp_path):
    run(compose_run([*BASE, "query.k=4", "query.top=3", "teacher.eps_equal=0.2"]), tmp_path)
    scan, log = messages(tmp_path / "log.mcap")
    assert "/preference" not in log and scan.metadata["pbrl"]["schema_version"] == "4"
    ranks, episodes = log["/ranking"], {e["episode"]: e for e in log["/episode"]}
    assert [r["preference"] for r in ranks] == list(range(len(ranks)))
    for r in ranks:
        eps = [int(e) for e in r["episodes"]]
        assert len(set(eps)) == 4 and all(
            episodes[e]["generation"] == r["generation"] and episodes[e]["role"] != "eval" for e in eps
        )
        assert r["returns"] == [episodes[e]["true_return"] for e in eps]
        assert r["predicted"] == [episodes[e]["predicted_return"] for e in eps]  # the model that selected, when asked
        order, groups, returns = r["order"], r["groups"], np.array(r["returns"])
        assert r["label"] == "ranked" and r["top"] == 3 and len(order) >= 3 and len(set(order)) == len(order)
        assert groups[0] == 0 and all(b - a in (0, 1) for a, b in zip(groups, groups[1:]))
        assert all(
            returns[order[i]] >= returns[order[i + 1]] for i in range(len(order) - 1)
        )  # the perfect teacher's order
        assert sorted(r["oracle_order"]) == [0, 1, 2, 3] and list(returns[r["oracle_order"]]) == sorted(
            returns, reverse=True
        )
        assert all(math.isnan(float(r[k])) for k in ("query_score", "response_s")) and r["source"] == "synthetic"
    per_gen = {}
    for r in ranks:
        per_gen[r["generation"]] = per_gen.get(r["generation"], 0) + 1
    assert [m["queries"] for m in log["/model"]] == [per_gen.get(g, 0) for g in range(10)]
    assert [m["steps"] for m in log["/model"]] == [
        3 * per_gen.get(g, 0) for g in range(10)
    ]  # 3 steps per top-3 ranking
    assert log["/generation"][-1]["preferences"] == len(ranks)


@pytest.mark.slow
def test_graded_pairs_are_logged_with_their_grades(tmp_path):
    run(compose_run([*BASE, "teacher=graded"]), tmp_path)
    _, log = messages(tmp_path / "log.mcap")
    edges = np.array([0.1, 0.5, 1.5]) * 0.3  # Copy Memory's return scale
    for p in log["/preference"]:
        d = abs(p["return_a"] - p["return_b"])
        grade = int(np.searchsorted(edges, d, side="right"))
        assert (p["label"], p["grade"]) == (("tie", 0) if grade == 0 else (p["oracle_label"], grade))
    assert {p["grade"] for p in log["/preference"]} >= {1, 2, 3}


@pytest.mark.slow
def test_bad_shapes_fail_before_compute(tmp_path):
    from pbrl.config import ConfigError

    for overrides, key in [
        (["query.k=1"], "query.k"),
        (["query.k=33"], "query.k"),
        (["query.top=1"], "query.top"),
        (["query.k=4", "query.top=4"], "query.top"),
        (["train.ranking_loss=listnet"], "train.ranking_loss"),
        (["query.k=4", "train.label_noise=0.1"], "train.label_noise"),
        (["query.k=4", "query=entropy", "model.ensemble=2"], "query.candidates"),
        (["query.k=7", "query=entropy", "model.ensemble=2", "query.candidates=10"], "query.k"),
        (["query.k=4", "query=entropy", "model.ensemble=2", "query.candidates=40000"], "query.candidates"),
        (["teacher.grades=[0.5,0.1]"], "teacher.grades"),
        (["teacher.grades=[0.1,0.2,0.3,0.4]"], "teacher.grades"),
        (["teacher=graded", "query.k=3"], "teacher.grades, query.k"),
        (["teacher=graded", "teacher.eps_equal=0.1"], "teacher.eps_equal"),
        (["teacher=graded", "condition=true_return"], "teacher.grades"),
    ]:
        with pytest.raises(ConfigError, match=key.replace(".", r"\.")):
            run(compose_run(overrides), tmp_path / "x")
        assert not (tmp_path / "x").exists()
