"""Issue 28, case 1: every record is checked against what pbrl's writer can produce (analysis.tables.check).
Each edit below keeps every CRC valid (tests/alter.py); the log is named altered with its first failing
field and kept out of the numbers, and the report over a folder of them analyses the good run alone."""

from __future__ import annotations

import json

import pytest
from alter import rewrite, set_fields
from helpers import compose_run

from analysis.report import command as report
from analysis.tables.dataset import load_dir
from analysis.tables.load import load_run
from pbrl.feedback.human.labels import LabelsFile
from pbrl.log.reader import LogError
from pbrl.loop import run

BASES = {"pair": [], "graded": ["teacher=graded"], "rank": ["query.k=4"]}


def edit(topic: str, **values):
    """A message_edit setting fields of the first message of `topic` (lists replaced whole)."""
    return set_fields(topic, values)


def ranked(topic="/ranking", **values):
    """Like edit, on the first ranked (not skipped) ranking."""
    return set_fields(topic, values, where=lambda m: m.label == "ranked")


def config_edit(change):
    def apply(meta: dict) -> dict:
        cfg = json.loads(meta["config"])
        change(cfg)
        return {**meta, "config": json.dumps(cfg)}

    return apply


def _set(path, value):
    def change(cfg):
        *head, last = path.split(".")
        for part in head:
            cfg = cfg[part]
        cfg[last] = value

    return change


def _drop_patience(cfg):
    del cfg["schedule"]["patience"]


# name -> (base, message_edit, metadata_edit, the words the reason must hold)
CASES = {
    "order_position_9": ("rank", ranked(order=[9, 0, 1, 2]), None, "order=[9, 0, 1, 2]"),
    "predicted_short": ("rank", edit("/ranking", predicted=[0.0]), None, "predicted holds 1 values"),
    "episodes_empty": ("rank", edit("/ranking", episodes=[]), None, "episodes holds 0 values"),
    "top_7": ("rank", edit("/ranking", top=7), None, "top=7"),
    "order_duplicate": ("rank", ranked(order=[0, 0, 1, 2]), None, "order=[0, 0, 1, 2]"),
    "groups_short": ("rank", ranked(groups=[0]), None, "groups holds 1 values"),
    "grade_99": ("graded", edit("/preference", grade=99), None, "grade=99"),
    "episode_a_huge": ("pair", edit("/preference", episode_a=10**12), None, "episode_a=1000000000000"),
    "label_bogus": ("pair", edit("/preference", label="bogus"), None, "label='bogus'"),
    "query_5": ("pair", None, config_edit(_set("query", 5)), "query is 5, not a section"),
    "query_k_text": ("pair", None, config_edit(_set("query.k", "4")), "query.k"),
    "teacher_x": ("pair", None, config_edit(_set("teacher", "x")), "teacher is 'x', not a section"),
    "no_patience": ("pair", None, config_edit(_drop_patience), "schedule.patience is missing"),
}


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    """good/<base>: one short run of each base; altered/<case>: a copy of its base with one edit."""
    root = tmp_path_factory.mktemp("record_checks")
    for name, overrides in BASES.items():
        run(compose_run(["budget.episodes=96", "seed=0", *overrides]), root / "good" / name)
    for case, (base, message_edit, metadata_edit, _) in CASES.items():
        dst = root / "altered" / case / "log.mcap"
        dst.parent.mkdir(parents=True)
        rewrite(root / "good" / base / "log.mcap", dst, message_edit=message_edit, metadata_edit=metadata_edit)
    return root


@pytest.mark.parametrize("case", sorted(CASES))
def test_each_edit_is_named_altered_with_its_field(folder, case):
    path = folder / "altered" / case / "log.mcap"
    with pytest.raises(LogError) as err:
        load_run(path, cache=None)
    assert str(err.value).startswith(f"{path}: altered log: "), err.value
    assert CASES[case][3] in str(err.value)


def test_the_good_runs_pass(folder):
    for name in BASES:
        load_run(folder / "good" / name / "log.mcap", cache=None)


def test_the_report_leaves_them_out_and_analyses_the_rest(folder, tmp_path, capsys):
    assert report.main([str(folder), "-o", str(tmp_path / "out"), "--no-cache", "--formats", "png"]) == 0
    err = capsys.readouterr().err
    for case in CASES:
        assert f"altered/{case}/log.mcap: altered log: " in err
    ds = load_dir(folder, progress=False, cache=None, jobs=1)
    assert sorted(r.run for r in ds.runs) == [f"good/{b}" for b in sorted(BASES)]


def _labels(path, label: str) -> None:
    f = LabelsFile(path, {"labeler": "t"})
    for i, answer in enumerate(("first", label)):
        f.add(
            source_log="x/log.mcap",
            run="x",
            task="copy_memory",
            condition="return_model",
            seed=0,
            pairs="random",
            preference=-1,
            generation=0,
            episode_a=2 * i,
            episode_b=2 * i + 1,
            label=answer,
            oracle_label="first",
            run_label="",
            prob_first=0.5,
            return_a=-1.0,
            return_b=-2.0,
            response_s=1.0,
            labeler="t",
        )
    f.close("complete")


def test_a_labels_file_with_label_bogus_is_named_and_left_out(folder, tmp_path):
    root = tmp_path / "runs"
    (root / "r").mkdir(parents=True)
    (root / "r" / "log.mcap").write_bytes((folder / "good" / "pair" / "log.mcap").read_bytes())
    _labels(root / "good.labels.mcap", "second")
    _labels(root / "bogus.labels.mcap", "bogus")
    ds = load_dir(root, progress=False, cache=None, jobs=1)
    assert set(ds.labels["labels_file"]) == {str(root / "good.labels.mcap")}
    assert [b.path.name for b in ds.bad] == ["bogus.labels.mcap"]
    assert "altered labels file: labels row 1: label='bogus'" in ds.bad[0].reason
