"""The `pbrl` command (pipelines/cli.py, pyproject's [project.scripts]): each subcommand runs its
module with the remaining arguments unchanged."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
import tomllib

from pbrl.log.reader import read_metadata
from pipelines import cli

ROOT = Path(__file__).resolve().parents[2]
# what pip's console-script wrapper for `pbrl = "pipelines.cli:main"` does
PBRL = [sys.executable, "-c", "import sys; from pipelines.cli import main; sys.exit(main())"]
EXPECTED = {  # by hand: the list, each with the module it aliases
    "train": ["-m", "pipelines.train"],
    "sweep": ["-m", "pipelines.train", "-m"],
    "report": ["-m", "analysis.report"],
    "replay": ["-m", "analysis.replay"],
    "evaluate": ["-m", "pipelines.evaluate"],
    "runs": ["-m", "analysis.runs"],
    "export": ["-m", "analysis.export"],
    "label": ["-m", "analysis.label"],
    "reproduce": ["-m", "pipelines.reproduce"],
    "stuck": ["-m", "analysis.stuck"],
    "variants": ["-m", "analysis.variants"],
    "calibration": ["-m", "analysis.calibration_trained"],
}


def test_the_console_script_is_declared():
    scripts = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["scripts"]
    assert scripts == {"pbrl": "pipelines.cli:main"}


def test_each_subcommand_is_its_module_with_the_arguments_unchanged(monkeypatch):
    args = ["task=pendulum_xy", "+experiment=paper", "hydra/launcher=pbrl_joblib", "--help", "a b", "-o", "x y"]
    for name, head in EXPECTED.items():
        ran = []
        monkeypatch.setattr(cli.os, "execv", lambda path, argv: ran.append((path, argv)))
        assert cli.main([name, *args]) == 0
        assert ran == [(sys.executable, [sys.executable, *head, *args])], name


def test_help_lists_every_subcommand_and_unknown_ones_are_an_error():
    out = subprocess.run([*PBRL, "--help"], capture_output=True, text=True, cwd=ROOT)
    assert out.returncode == 0
    for name, head in EXPECTED.items():
        assert any(
            line.split()[:1] == [name] and " ".join(line.split()[1:]) == "python " + " ".join(head)
            for line in out.stdout.splitlines()
        ), name
    bad = subprocess.run([*PBRL, "trian"], capture_output=True, text=True, cwd=ROOT)
    assert bad.returncode == 2 and "unknown subcommand 'trian'" in bad.stderr and bad.stdout == ""


def test_every_command_module_is_a_subcommand():
    """Every module of analysis/ and pipelines/ that runs as `python -m` (has a `__main__` block, or is
    a package's __main__) is reachable through `pbrl`; found from the sources, not from cli.COMMANDS."""
    found = set()
    for path in [*(ROOT / "analysis").rglob("*.py"), *(ROOT / "pipelines").glob("*.py")]:
        text = path.read_text()
        module = ".".join(path.relative_to(ROOT).with_suffix("").parts)
        if path.name == "__main__.py":
            found.add(module.removesuffix(".__main__"))
        elif 'if __name__ == "__main__":' in text and module != "pipelines.cli":
            found.add(module)
    assert {module for module, _ in cli.COMMANDS.values()} == found


@pytest.mark.slow
def test_subcommand_help_is_the_modules_own():
    via = subprocess.run([*PBRL, "runs", "--help"], capture_output=True, text=True, cwd=ROOT)
    direct = subprocess.run([sys.executable, "-m", "analysis.runs", "--help"], capture_output=True, text=True, cwd=ROOT)
    assert via.returncode == direct.returncode == 0 and via.stdout == direct.stdout


@pytest.mark.slow
def test_train_and_sweep_run_like_the_modules(tmp_path):
    tiny = ["task=copy_memory", "budget.episodes=64", "log.progress=false"]
    done = subprocess.run(
        [*PBRL, "train", *tiny, "seed=3", f"hydra.run.dir={tmp_path / 'one'}"], capture_output=True, text=True, cwd=ROOT
    )
    assert done.returncode == 0, done.stderr
    meta = read_metadata(tmp_path / "one" / "log.mcap")
    assert (meta["task"], meta["seed"]) == ("copy_memory", "3")
    swept = subprocess.run(
        [*PBRL, "sweep", *tiny, "seed=0,1", f"hydra.sweep.dir={tmp_path / 'grid'}"],
        capture_output=True,
        text=True,
        cwd=ROOT,
    )
    assert swept.returncode == 0, swept.stderr
    assert sorted(p.parent.name for p in (tmp_path / "grid").rglob("log.mcap")) == ["seed0", "seed1"]
