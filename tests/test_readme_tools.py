"""The front page, the docs and the tools agree: the extras getting-started lists are pyproject's,
the README's two commands are the ones getting-started gives, and `reproduce --help` says what the
docs say of incomplete runs (they resume)."""

import re
from pathlib import Path

import tomllib

from pipelines import reproduce

ROOT = Path(__file__).resolve().parents[1]


def _commands(text: str) -> list[str]:
    return re.findall(r"```bash\n(python3 -m venv[^\n]*)\n```", text)


def test_getting_started_lists_every_extra_of_pyproject():
    extras = set(tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["optional-dependencies"])
    page = (ROOT / "docs" / "getting-started.md").read_text()
    paragraph = page[page.index("Extras (`pyproject.toml`") :].split("\n\n")[0]
    assert set(re.findall(r"`([a-z0-9]+)`", paragraph)) >= extras


def test_the_readme_gives_the_two_commands_of_getting_started():
    readme = _commands((ROOT / "README.md").read_text())
    assert len(readme) == 2 and "pipelines.train" in readme[0] and "pytest" in readme[1]
    assert readme == _commands((ROOT / "docs" / "getting-started.md").read_text())


def test_reproduce_says_incomplete_runs_resume():
    text = " ".join(reproduce.build_parser().format_help().split())
    assert "incomplete ones resume from their last checkpoint" in text and "re-run" not in text
    assert "resumes from its checkpoint" in (ROOT / "docs" / "sweeps.md").read_text()
