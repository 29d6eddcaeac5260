"""Issue 28, case 2: honest runs without a single answered preference (every answer a skip or a tie),
or of one generation and one answer, are reported: their accuracy, error rate and calibration read
"no answered preferences", never a number or a traceback."""

from __future__ import annotations

import pytest
from helpers import compose_run

from analysis.report import command as report
from pbrl.loop import run

NONE_ANSWERED = {
    "all_skips": ["teacher=skip", "teacher.skip_below=3e38"],
    "all_ties": ["teacher=equal", "teacher.eps_equal=3e38"],
    "one_huge_grade": ["teacher=graded", "teacher.grades=[3e38]"],
}
ONE_ANSWER = ["budget.episodes=32", "schedule.patience=1", "schedule.max_per_generation=1", "schedule.pretrain=0"]


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    root = tmp_path_factory.mktemp("degenerate")
    for name, overrides in NONE_ANSWERED.items():
        run(compose_run(["budget.episodes=96", "seed=0", *overrides]), root / name)
    run(compose_run(["seed=0", *ONE_ANSWER]), root / "one_answer")
    return root


@pytest.mark.parametrize("name", sorted(NONE_ANSWERED))
def test_a_run_without_answers_is_reported_as_such(folder, name, tmp_path, capsys):
    out = tmp_path / "out"
    assert report.main([str(folder / name), "-o", str(out), "--no-cache", "--formats", "png"]) == 0
    text = (out / "report.md").read_text()
    assert f"- `{name}`: no answered preferences (48 asked, all skips or ties)" in text
    assert "Traceback" not in capsys.readouterr().err


def test_one_generation_one_answer_and_the_folder_together(folder, tmp_path):
    out = tmp_path / "out"
    assert report.main([str(folder), "-o", str(out), "--no-cache", "--formats", "png"]) == 0
    text = (out / "report.md").read_text()
    assert "`one_answer`" not in text.split("## Runs without answered preferences")[1]
    for name in NONE_ANSWERED:
        assert f"- `{name}`: no answered preferences" in text
