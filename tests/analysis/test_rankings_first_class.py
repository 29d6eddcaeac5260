"""Issue 28, case 5: rankings are queries everywhere pairs are: `analysis.runs` counts them, a replay
plots their accuracy and rate and lists them beside the metrics; and only keys
that change a run separate groups (query.k=4 and +shape=rank4 differ only in a fixed_rate key that
early stopping never reads)."""

from __future__ import annotations

import json

import pytest
from helpers import compose_run

from analysis.commands import replay, runs
from analysis.tables import groups
from analysis.tables.load import load_run
from pbrl.config import to_dict
from pbrl.loop import run


@pytest.fixture(scope="module")
def ranking_log(tmp_path_factory):
    root = tmp_path_factory.mktemp("rank_runs")
    run(compose_run(["budget.episodes=96", "seed=0", "query.k=4"]), root / "k4")
    return root / "k4" / "log.mcap"


def test_runs_counts_the_rankings(ranking_log):
    n = len(load_run(ranking_log, cache=None).tables["rankings"])
    assert n > 0
    for verify in (False, True):
        assert runs.list_runs(ranking_log, verify=verify)["preferences"].tolist() == [n]


def test_keys_a_run_never_reads_do_not_separate_groups():
    a = to_dict(compose_run(["query.k=4"]))
    b = to_dict(compose_run(["+shape=rank4", "train.ranking_loss=" + a["train"]["ranking_loss"]]))
    c = json.loads(json.dumps(a))
    c["teacher"]["labeler"] = "someone"
    labels = groups.assign({"a": ("t", "x", a), "b": ("t", "x", b), "c": ("t", "x", c)})
    assert labels == {"a": "x", "b": "x", "c": "x"}
    d = json.loads(json.dumps(a))
    d["schedule"]["name"] = "fixed_rate"
    d["schedule"]["episodes_per_preference"] = 42.0
    assert len(set(groups.assign({"a": ("t", "x", a), "d": ("t", "x", d)}).values())) == 2


def _rrd_columns(path, entity: str) -> dict[str, list]:
    """The non-static rows of one entity of an .rrd, column by column."""
    import rerun.chunk

    reader = rerun.chunk.RrdReader(path)
    (recording,) = reader.recordings()
    out: dict[str, list] = {}
    for chunk in reader.stream(store=recording).collect().stream().to_chunks():
        if chunk.entity_path == entity and not chunk.is_static:
            for name, values in chunk.to_record_batch().to_pydict().items():
                out.setdefault(name, []).extend(values)
    return out


def test_a_ranking_runs_replay_has_its_accuracy_rate_and_rankings(ranking_log, tmp_path):
    out = tmp_path / "k4.rrd"
    assert replay.main([str(ranking_log), "-o", str(out), "--no-progress", "--generations", "last"]) == 0
    rankings = load_run(ranking_log, cache=None).tables["rankings"]
    accuracy = _rrd_columns(out, "/metrics/accuracy")
    for generation, got in zip(accuracy["generation"], accuracy["Scalars:scalars"]):
        shares = []  # each ranking's share of implied pairs the model had right, counted pair by pair
        for r in rankings[rankings["generation"] == generation].itertuples():
            rank = {int(p): int(g) for p, g in zip(r.order, r.groups)}
            pairs = [(i, j) for i in range(4) for j in range(i + 1, 4) if rank.get(i, 9) != rank.get(j, 9)]
            right = [
                0.5
                if r.predicted[i] == r.predicted[j]
                else float((r.predicted[i] > r.predicted[j]) == (rank.get(i, 9) < rank.get(j, 9)))
                for i, j in pairs
            ]
            shares.append(sum(right) / len(right))
        assert abs(got[0] - sum(shares) / len(shares)) < 1e-12
    assert len(accuracy["generation"]) == rankings["generation"].nunique()
    rate = _rrd_columns(out, "/metrics/preference_rate")
    assert len(rate["generation"]) == len(accuracy["generation"])
    texts = _rrd_columns(out, "/preferences")["TextLog:text"]
    assert len(texts) == len(rankings) and all(" > " in t and "implied pairs" in t for (t,) in texts)
