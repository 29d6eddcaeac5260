"""Issue 28, case 5: rankings are queries everywhere pairs are: `analysis.runs` counts them; and only keys
that change a run separate groups (query.k=4 and +shape=rank4 differ only in a fixed_rate key that
early stopping never reads)."""

from __future__ import annotations

import json

import pytest
from helpers import compose_run

from analysis.commands import runs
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
