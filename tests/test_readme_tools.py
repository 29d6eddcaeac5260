"""The README and the tools agree: the extras it lists are pyproject's, and `reproduce --help` says
what the README says of incomplete runs (they resume)."""

import re
from pathlib import Path

import tomllib

from pipelines import reproduce

ROOT = Path(__file__).resolve().parents[1]


def test_the_readme_lists_every_extra_of_pyproject():
    extras = set(tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["optional-dependencies"])
    readme = (ROOT / "README.md").read_text()
    paragraph = readme[readme.index("Extras (`pyproject.toml`)") :].split("\n\n")[0]
    assert set(re.findall(r"`([a-z0-9]+)`", paragraph)) >= extras


def test_reproduce_says_incomplete_runs_resume():
    text = " ".join(reproduce.build_parser().format_help().split())
    assert "incomplete ones resume from their last checkpoint" in text and "re-run" not in text
    readme = (ROOT / "README.md").read_text()
    assert "resumes from its checkpoint" in readme
