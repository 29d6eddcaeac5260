"""analysis.label in a real browser: a person labels a saved log's queries; the labels file points
back at the source log's episodes, with the oracle's label and the model's P(first) checked against
the source log's own records; an existing labels file is refused; the report shows agreement."""

from __future__ import annotations

import threading

import numpy as np
import pandas as pd
import pytest

pytest.importorskip("starlette")
pytest.importorskip("uvicorn")

from helpers import compose_run, messages

import analysis.commands.label as label_cli
from analysis.metrics import human
from analysis.report.command import main as report_main
from pbrl.log.reader import iter_log
from pbrl.loop import run


@pytest.fixture(scope="module")
def source(tmp_path_factory):
    root = tmp_path_factory.mktemp("label_src")
    run(compose_run(["task=copy_memory", "budget.episodes=96", "seed=5"]), root / "run")
    return root


def _records(path):
    from google.protobuf.json_format import MessageToDict

    return [
        MessageToDict(
            m,
            preserving_proto_field_name=True,
            always_print_fields_with_no_presence=True,
            unquote_int64_if_possible=True,
        )
        for _, m, _ in iter_log(path)
    ]


@pytest.mark.slow
def test_label_a_saved_log_then_report(source, page, tmp_path, monkeypatch):
    out = tmp_path / "labels.mcap"
    urls: list[str] = []
    monkeypatch.setattr(label_cli, "announce", urls.append)
    codes: list[int] = []
    thread = threading.Thread(
        target=lambda: codes.append(label_cli.main([str(source), "-o", str(out), "--n", "3", "--labeler", "ann"])),
        daemon=True,
    )
    thread.start()
    for _ in range(400):
        if urls:
            break
        thread.join(0.05)
    page.goto(urls[0].split(": ", 1)[1])
    given = []
    for k, (how, answer) in enumerate([("click", "Left is better"), ("key", "c"), ("key", "ArrowRight")]):
        page.wait_for_function(f"() => document.querySelector('#progress').textContent.includes('pair {k + 1} of 3')")
        page.wait_for_selector("button[aria-label='Equal']:not([disabled])")
        if how == "click":
            page.get_by_role("button", name=answer, exact=True).click()
        else:
            page.keyboard.press(answer)
        given.append({"Left is better": "first", "c": "skip", "ArrowRight": "second"}[answer])
    thread.join(20)
    assert codes == [0]

    labels = _records(out)
    assert [r["label"] for r in labels] == given and all(
        r["labeler"] == "ann" and r["pairs"] == "queries" for r in labels
    )
    _, src = messages(source / "run" / "log.mcap")
    episodes = {e["episode"]: e for e in src["/episode"]}
    queries = {p["preference"]: p for p in src["/preference"]}
    for r in labels:  # every label points at a query of the source log, with its own numbers
        q = queries[r["preference"]]
        assert (r["episode_a"], r["episode_b"], r["generation"]) == (q["episode_a"], q["episode_b"], q["generation"])
        ra, rb = episodes[r["episode_a"]]["true_return"], episodes[r["episode_b"]]["true_return"]
        assert r["oracle_label"] == ("first" if ra > rb else "second" if ra < rb else "tie")
        assert r["prob_first"] == q["prob_first"] and r["run_label"] == q["label"]

    assert label_cli.main([str(source), "-o", str(out)]) == 2  # never overwritten
    assert len(_records(out)) == 3

    # The report: agreement with the oracle and with the model, counted here by hand.
    answered = [r for r in labels if r["label"] != "skip"]
    oracle_hits = np.mean([r["label"] == r["oracle_label"] for r in answered])
    model_hits = np.mean([(r["prob_first"] > 0.5) == (r["label"] == "first") for r in answered])
    (source / "labels.mcap").write_bytes(out.read_bytes())
    try:
        assert report_main([str(source), "-o", str(tmp_path / "report"), "--no-progress", "--formats", "png"]) == 0
    finally:
        (source / "labels.mcap").unlink()
    table = pd.read_csv(tmp_path / "report" / "human.csv")
    row = table[(table["origin"] == "offline") & (table["labeler"] == "all")].iloc[0]
    assert (row["answers"], row["skips"]) == (3, 1)
    assert row["human_oracle"] == pytest.approx(oracle_hits) and row["human_model"] == pytest.approx(model_hits)
    assert "## Human labels" in (tmp_path / "report" / "report.md").read_text()


def test_agreement_by_hand():
    frame = pd.DataFrame(
        [  # label, oracle, P(first)
            ("first", "first", 0.9),
            ("first", "second", 0.7),
            ("second", "second", 0.5),
            ("tie", "tie", 0.2),
            ("skip", "first", 0.9),
            ("second", "first", float("nan")),
        ],
        columns=["label", "oracle_label", "prob_first"],
    ).assign(task="copy_memory", origin="live", labeler="bo", response_s=[1.0, 2.0, 3.0, 4.0, 5.0, 6.0])
    row = human.agreement(frame).iloc[0]
    assert (row["answers"], row["skips"], row["ties"]) == (6, 1, 1)
    assert row["human_oracle"] == pytest.approx(3 / 5)  # first, second, tie right; first, second wrong
    assert row["human_model"] == pytest.approx((1 + 1 + 0.5) / 3) and row["model_pairs"] == 3  # p = 0.5 counts half
    assert row["median_response_s"] == 3.5


def test_bad_input(tmp_path, source):
    existing = tmp_path / "x.mcap"
    existing.write_bytes(b"keep")
    assert label_cli.main([str(source), "-o", str(existing)]) == 2
    assert existing.read_bytes() == b"keep"
    assert label_cli.main([str(tmp_path / "nothing"), "-o", str(tmp_path / "y.mcap")]) == 2
    assert not (tmp_path / "y.mcap").exists()


def test_random_pairs(source):
    from analysis.tables.load import load_run

    run_ = load_run(source / "run" / "log.mcap", tables=("episodes", "preferences"))
    pairs = label_cli.choose_pairs([run_], "random", 20, np.random.default_rng(0))
    e = run_.tables["episodes"].set_index("episode")
    assert len(pairs) == 20 and (pairs["preference"] == -1).all() and (pairs["episode_a"] != pairs["episode_b"]).all()
    for p in pairs.itertuples():
        a, b = e.loc[p.episode_a], e.loc[p.episode_b]
        assert a.generation == b.generation == p.generation and a.role != "eval" and b.role != "eval"
        assert p.prob_first == pytest.approx(1 / (1 + np.exp(b.predicted_return - a.predicted_return)))
