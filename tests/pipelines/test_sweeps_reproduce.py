"""pipelines.reproduce: the grid with a chosen launcher, then the analysis report."""

from __future__ import annotations

import shlex
import subprocess
import sys
from importlib.util import find_spec
from pathlib import Path

import pytest

from pipelines import reproduce

ROOT = Path(__file__).resolve().parents[2]


def dry_run(capsys, *argv: str) -> tuple[list[str], list[str]]:
    assert reproduce.main(["--dry-run", *argv]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert len(lines) == 2
    return shlex.split(lines[0])[1:], shlex.split(lines[1])[1:]  # without the python executable


@pytest.mark.parametrize(
    "launcher,config",
    [
        ("basic", "basic"),
        ("joblib", "pbrl_joblib"),
        ("submitit_local", "pbrl_submitit_local"),
        ("submitit_slurm", "pbrl_submitit_slurm"),
        ("ray", "pbrl_ray"),
    ],
)
def test_commands_for_each_launcher(capsys, launcher, config):
    train, report = dry_run(capsys, "--launcher", launcher)
    assert train[:6] == [
        "-m",
        "pipelines.train",
        "-m",
        "+experiment=paper",
        f"hydra/launcher={config}",
        "hydra.sweep.dir=multirun/paper",
    ]
    assert ("hydra.sweeper.max_batch_size" in " ".join(train)) == (launcher == "submitit_local")
    assert ("log.progress=false" in train) == (launcher != "basic")  # one progress bar at a time only
    assert report == ["-m", "analysis.report", "multirun/paper", "-o", "reports/paper"]


def test_default_is_joblib_and_overrides_pass_through(capsys):
    train, report = dry_run(capsys, "--quick", "seed=0,1", "budget.episodes=64", "--sweep-dir", "/x/s", "-o", "/x/r")
    assert train[3:] == [
        "+experiment=quick",
        "hydra/launcher=pbrl_joblib",
        "hydra.sweep.dir=/x/s",
        "log.progress=false",
        "seed=0,1",
        "budget.episodes=64",
    ]
    assert report == ["-m", "analysis.report", "/x/s", "-o", "/x/r"]


@pytest.mark.slow
def test_help_names_every_launcher():
    out = subprocess.run(
        [sys.executable, "-m", "pipelines.reproduce", "--help"], cwd=ROOT, capture_output=True, text=True, timeout=60
    )
    assert out.returncode == 0
    for name in reproduce.LAUNCHERS:
        assert name in out.stdout
    assert "--quick" in out.stdout and "resume" in out.stdout


@pytest.mark.slow
def test_end_to_end_tiny(tmp_path):
    """Two tiny runs through the whole pipeline: the grid, then the report over the sweep folder."""
    has_report = find_spec("analysis.report") is not None
    sweep, out = tmp_path / "sweep", tmp_path / "report"
    cmd = [
        sys.executable,
        "-m",
        "pipelines.reproduce",
        "--quick",
        "--launcher",
        "basic",
        "--sweep-dir",
        str(sweep),
        "-o",
        str(out),
        *([] if has_report else ["--no-report"]),
        "task=copy_memory",
        "condition=return_model,true_return",
        "seed=0",
        "budget.episodes=64",
        "log.progress=false",
    ]
    res = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=180)
    assert res.returncode == 0, res.stdout[-3000:] + res.stderr[-3000:]
    assert {p.parent.name for p in sweep.rglob("log.mcap")} == {"seed0"}
    assert {p.parent.parent.name for p in sweep.rglob("log.mcap")} == {"return_model", "true_return"}
    assert "+ " in res.stdout and "pipelines.train -m +experiment=quick hydra/launcher=basic" in res.stdout
    if not has_report:
        pytest.skip("analysis/report.py is not there yet: the grid ran, the report step was left out")
    assert str(out.resolve()) in res.stdout
    assert any(p.suffix in (".png", ".pdf", ".svg") for p in out.rglob("*"))
