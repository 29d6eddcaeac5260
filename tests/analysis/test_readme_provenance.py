"""Generated README sections against hand-made CSVs, and provenance.json."""

import json
import time
from types import SimpleNamespace

import pandas as pd
import pytest

from analysis.report import provenance, readme

README = """# Results

Prose written by hand: 0.5 of the runs, 99 % sure (not checked).

<!-- generated: claims -->
old table
<!-- end generated -->

<!-- generated: runs.csv columns=run,final digits=2 -->
<!-- end generated -->
"""


@pytest.fixture
def folder(tmp_path):
    pd.DataFrame(
        {
            "section": ["5.1", "fn. 14"],
            "claim": ["copy_memory: memory matters", "pendulum_xy: about -400 (sd 200)"],
            "paper": ["memory drastically better", "-400 ± 200"],
            "pbrl": ["-0.0861 vs -1.56", "-309 ± 2.6e+02"],
            "n": ["8 vs 8", "8"],
            "effect": [1.473912, -309.2049],
            "ci_low": [1.41, -330.0],
            "ci_high": [1.53, -290.5],
            "p": [0.000155400, 0.0078125],
            "verdict": ["yes", "yes"],
            "note": ["", ""],
        }
    ).to_csv(tmp_path / "claims.csv", index=False)
    pd.DataFrame({"run": ["a/seed0", "b/seed1"], "final": [-0.123456, -1.2161], "other": [5.0, 6.0]}).to_csv(
        tmp_path / "runs.csv", index=False
    )
    (tmp_path / "README.md").write_text(README)
    return tmp_path


def test_regenerate_writes_the_sections_from_the_csvs_and_leaves_the_prose(folder):
    assert readme.regenerate(folder / "README.md", folder) == ["claims.csv", "runs.csv"]
    text = (folder / "README.md").read_text()
    assert "old table" not in text and "Prose written by hand: 0.5 of the runs" in text
    assert (
        "| 5.1 | copy_memory: memory matters | memory drastically better | -0.0861 vs -1.56 | 8 vs 8 | 1.47 |" in text
    )
    assert "| a/seed0 | -0.12 |" in text and "other" not in text  # the chosen columns at 2 digits
    assert readme.check(folder / "README.md", folder) == [] and readme.stale(folder / "README.md", folder) == []
    assert readme.regenerate(folder / "README.md", folder) and (folder / "README.md").read_text() == text  # idempotent


def test_check_finds_a_number_that_was_typed_or_rounded_wrong(folder):
    readme.regenerate(folder / "README.md", folder)
    text = (folder / "README.md").read_text()
    (folder / "README.md").write_text(text.replace("| 1.47 |", "| 1.48 |").replace("| -1.2 |", "| -1.22 |"))
    problems = readme.check(folder / "README.md", folder)
    assert problems == ["claims.csv: 1.48 is not in the CSV (at the rounding shown)"]  # -1.22 is -1.2161 rounded
    assert readme.stale(folder / "README.md", folder) == ["claims.csv", "runs.csv"]
    assert readme.main([str(folder), "--check"]) == 1


def test_numbers_match_at_the_rounding_they_are_shown_with():
    held = readme.csv_numbers(pd.DataFrame({"x": [0.0861234, 1130.4], "t": ["13-15", "p = 0.0078"]}))
    assert sorted(held) == sorted([0.0861234, 1130.4, 13.0, 15.0, 0.0078])
    assert readme._parse("-1.13e+03") == (-1130.0, 5.0) and readme._parse("0.086") == (0.086, 0.0005)


def test_an_unclosed_section_is_an_error(tmp_path):
    with pytest.raises(ValueError, match="end generated"):
        readme.sections("<!-- generated: claims -->\n| x |\n")


def _run(task, condition, seed, group=None, **meta):
    md = {"task": task, "condition": condition, "seed": str(seed), "pbrl_version": "0.3.0", **meta}
    run = f"{task}/{group or condition}/seed{seed}"
    identity = {"run": run, "task": task, "condition": condition, "group": group or condition, "seed": seed}
    return SimpleNamespace(metadata=md, identity=identity)


def test_provenance_names_commits_machine_command_and_the_missing_runs(tmp_path):
    runs = [_run("copy_memory", c, s) for c in provenance.PAPER_GRID["conditions"] for s in range(8)]
    runs += [_run("pendulum_xy", "true_return", s, git_commit="abc123") for s in range(7)]  # seed 7 missing
    started = time.time() - 2.0
    path = provenance.write(
        tmp_path,
        runs,
        tmp_path,
        started,
        argv=["python", "-m", "analysis.report"],
        expected=provenance.expected_for(runs),
    )
    p = json.loads(path.read_text())
    assert p["runs_commits"]["commits"] == {"abc123": 7, "unknown": 32}
    assert p["runs_commits"]["pbrl_versions"] == {"0.3.0": 39}
    assert p["analysis"]["commit"] != "" and p["analysis"]["dirty"] in (True, False, None)
    assert p["command"] == ["python", "-m", "analysis.report"] and p["wall_s"] >= 2.0
    assert p["machine"]["cores"] >= 1 and p["machine"]["cpu"]
    missing = p["runs"]["missing"]
    assert len(missing) == 64 - 39 and "pendulum_xy/true_return/seed7" in missing and p["runs"]["unexpected"] == []
    assert provenance.expected_for([_run("gym", "true_return", 0)]) is None
    assert "missing" not in provenance.grid([_run("gym", "x", 0).identity], None)


def test_an_experiment_within_one_condition_is_not_measured_against_the_paper_grid(tmp_path):
    """Five query shapes of the return model on one seed: five runs present, each named once, and no
    paper-grid cells called missing (their groups tell settings apart within the condition)."""
    shapes = ["pairs", "pairs_x2", "rank4", "rank4_pairwise", "graded"]
    runs = [_run("copy_memory", "return_model", 0, group=f"return_model · shape={s}") for s in shapes]
    assert provenance.expected_for(runs) is None
    p = json.loads(provenance.write(tmp_path, runs, tmp_path, time.time(), argv=["x"], expected=None).read_text())
    assert p["runs"]["present"] == sorted(f"copy_memory/return_model · shape={s}/seed0" for s in shapes)
    assert "missing" not in p["runs"]


def test_the_analysis_commit_is_unknown_outside_a_checkout(tmp_path):
    assert provenance.analysis_commit(tmp_path) == {"commit": "unknown", "dirty": None, "path": str(tmp_path)}
    (tmp_path / "cpuinfo").write_text("processor\t: 0\nmodel name\t: Test CPU 3000\n")
    assert provenance.cpu_model(tmp_path / "cpuinfo") == "Test CPU 3000"
