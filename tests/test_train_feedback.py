"""Runs with noisy teachers, ensembles, hard queries and other schedules: reproducible, resumable,
and what the log says about each preference."""

from __future__ import annotations

import math

import pytest
from helpers import Killed, compose_run, die_at_generation, messages

from pbrl.loop import run

NOISY = [  # 10 Copy Memory generations each
    ["teacher=stochastic", "model.ensemble=3", "query=disagreement", "train.label_noise=0.1", "model.dropout=0.1"],
    [
        "teacher=mistake25",
        "model.ensemble=3",
        "query=entropy",
        "query.candidates=40",
        "schedule=fixed_rate",
        "teacher.gamma=0.9",
    ],
]
BASE = ["task=copy_memory", "budget.episodes=320", "seed=2"]


@pytest.mark.parametrize("extra", NOISY, ids=["stochastic-disagreement", "mistake-entropy-fixed_rate"])
@pytest.mark.slow
def test_same_seed_same_log_and_kill_resume_gives_it_again(tmp_path, monkeypatch, extra):
    cfg = compose_run([*BASE, *extra, "checkpoint.every=3"])
    run(cfg, tmp_path / "a")
    run(compose_run([*BASE, *extra, "checkpoint.every=3"]), tmp_path / "b")
    _, a = messages(tmp_path / "a" / "log.mcap")
    _, b = messages(tmp_path / "b" / "log.mcap")
    assert a == b

    # Kill at generation 7 (after the checkpoint at 6), then run again: the same log.
    die_at_generation(monkeypatch, 7)
    with pytest.raises(Killed):
        run(cfg, tmp_path / "c")
    monkeypatch.undo()
    summary = run(cfg, tmp_path / "c")
    assert summary.resumed_from == 6
    _, c = messages(tmp_path / "c" / "log.mcap")
    assert c == a


@pytest.mark.slow
def test_what_the_log_says_about_noisy_hard_queries(tmp_path):
    run(compose_run([*BASE, "teacher=mistake25", "model.ensemble=3", "query=disagreement"]), tmp_path)
    scan, log = messages(tmp_path / "log.mcap")
    prefs = log["/preference"]
    assert scan.metadata["pbrl"]["ensemble"] == "3" and scan.metadata["pbrl"]["teacher"] == "mistake"
    assert all(p["source"] == "synthetic" and p["labeler"] == "" and math.isnan(float(p["response_s"])) for p in prefs)
    oracle = {"first": lambda p: p["return_a"] > p["return_b"], "second": lambda p: p["return_a"] < p["return_b"]}
    assert all(oracle.get(p["oracle_label"], lambda p: p["return_a"] == p["return_b"])(p) for p in prefs)
    wrong = sum(p["label"] != p["oracle_label"] for p in prefs)
    assert 0 < wrong < len(prefs) / 2  # a quarter flipped
    # early stopping with hard queries: each round starts with a uniform probe (score NaN), then alternates
    for g in range(10):
        scores = [float(p["query_score"]) for p in prefs if p["generation"] == g]
        assert all(math.isnan(s) == (k % 2 == 0) for k, s in enumerate(scores))
        picked = [s for s in scores if not math.isnan(s)]
        assert picked == sorted(picked, reverse=True)  # the best remaining candidate first


def test_skipped_pairs_are_logged_but_never_trained_on(tmp_path):
    run(compose_run([*BASE, "teacher=skip", "task.skip_below=-2.2", "budget.episodes=96"]), tmp_path)
    _, log = messages(tmp_path / "log.mcap")
    prefs = log["/preference"]
    skips = [p for p in prefs if p["label"] == "skip"]
    assert skips and all(max(p["return_a"], p["return_b"]) < -2.2 for p in skips)
    assert all(max(p["return_a"], p["return_b"]) >= -2.2 for p in prefs if p["label"] != "skip")
    for r in log["/model"]:  # one gradient step per answered preference
        answered = sum(p["label"] != "skip" for p in prefs if p["generation"] == r["generation"])
        assert r["steps"] == answered
