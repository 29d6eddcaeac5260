"""Numbers generated, never copied: every generated section of the results READMEs is what its CSVs
give now (analysis.report.readme), and no number inside one differs from its CSV."""

from pathlib import Path

import pytest

from analysis.report import readme

ROOT = Path(__file__).resolve().parents[1]
FOLDERS = ["results/paper", "results/robust", "results/feedback_shapes"]


@pytest.mark.parametrize("folder", FOLDERS)
def test_generated_sections_are_current_and_every_number_is_in_a_csv(folder):
    path = ROOT / folder / "README.md"
    assert "<!-- generated:" in path.read_text(), f"{folder}/README.md has no generated section"
    assert readme.stale(path, ROOT / folder) == []
    assert readme.check(path, ROOT / folder) == []
