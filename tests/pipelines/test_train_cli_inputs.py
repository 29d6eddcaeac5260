"""Bad input on the command line is one line, exit 2, before any compute, and a refused run writes nothing
(issue 28): a float beyond float32, a typo in a key or a group option (with the nearest valid one), a missing
extra, a port in use. The expected lines are written by hand from conf/ and pbrl/config/schema.py."""

from __future__ import annotations

import socket
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
TINY = ["budget.episodes=64", "log.progress=false"]
NO_STARLETTE = (  # the `human` extra missing: importing starlette fails, as where it is not installed
    "import runpy, sys; sys.modules['starlette'] = None; sys.argv[0] = 'train'; "
    "runpy.run_module('pipelines.train', run_name='__main__')"
)


def train(*args: str, python: list[str] | None = None) -> subprocess.CompletedProcess:
    command = python or ["-m", "pipelines.train"]
    return subprocess.run([sys.executable, *command, *args], cwd=ROOT, capture_output=True, text=True, timeout=600)


def one_line(out: subprocess.CompletedProcess) -> str:
    """The run's only line of output; exit code 2."""
    lines = (out.stdout + out.stderr).splitlines()
    assert out.returncode == 2 and len(lines) == 1, (out.returncode, out.stdout + out.stderr)
    return lines[0]


@pytest.mark.parametrize(
    "override,line",
    [
        ("budget.episode=100", "unknown key budget.episode; did you mean budget.episodes?"),
        ("+budget.episode=100", "unknown key budget.episode; did you mean budget.episodes?"),
        ("bugdet.episodes=100", "unknown key bugdet.episodes; did you mean budget.episodes?"),
        ("task=copy_memroy", "task=copy_memroy: no such option in conf/task/; did you mean task=copy_memory?"),
        (
            "condition=retrn_model",
            "condition=retrn_model: no such option in conf/condition/; did you mean condition=return_model?",
        ),
        ("teacher=orcale", "teacher=orcale: no such option in conf/teacher/; did you mean teacher=oracle?"),
        ("query=entopy", "query=entopy: no such option in conf/query/; did you mean query=entropy?"),
        (
            "schedule=fixd_rate",
            "schedule=fixd_rate: no such option in conf/schedule/; did you mean schedule=fixed_rate?",
        ),
        ("+experiment=quik", "+experiment=quik: no such option in conf/experiment/; did you mean +experiment=quick?"),
        ("+shape=rank5", "+shape=rank5: no such option in conf/shape/; did you mean +shape=rank4?"),
        ("hydra.run.dirr=x", "unknown key hydra.run.dirr; did you mean hydra.run.dir?"),
        ("train.lr=abc", "train.lr='abc'; allowed: a number in (0, 3.40282e+38]"),
        ("train.lr=1e39", "train.lr=1e+39; allowed: a number in (0, 3.40282e+38]"),
        (
            "teacher.return_scale=1e39",
            "teacher.return_scale=1e+39; allowed: null (task.return_scale) or a number in (0, 3.40282e+38]",
        ),
    ],
)
def test_a_typo_or_a_bad_value_is_one_line_naming_the_nearest_valid_one(tmp_path, override, line):
    job = tmp_path / "job"
    assert one_line(train(override, *TINY, f"hydra.run.dir={job}")) == f"error: invalid config: {line}"
    assert not job.exists()


def test_a_typo_in_a_sweep_is_one_line_too(tmp_path):
    out = train("-m", "task=copy_memory,copy_memroy", *TINY, f"hydra.sweep.dir={tmp_path / 'sweep'}")
    assert one_line(out) == (
        "error: invalid config: task=copy_memroy: no such option in conf/task/; did you mean task=copy_memory?"
    )


def test_a_run_refused_for_its_config_leaves_no_folder_and_no_train_log(tmp_path):
    job = tmp_path / "runs" / "job"
    assert one_line(train("seed=-1", *TINY, f"hydra.run.dir={job}")).startswith("error: invalid config: seed=-1; ")
    assert not job.exists()  # Hydra made it (and train.log) for the run: removed again


def test_a_refused_run_leaves_a_folder_that_was_there_as_it_was(tmp_path):
    job = tmp_path / "job"
    job.mkdir()
    assert one_line(train("train.lr=0", *TINY, f"hydra.run.dir={job}")).startswith("error: invalid config: train.lr=")
    assert job.is_dir() and list(job.iterdir()) == []


def test_teacher_human_without_the_human_extra_is_refused_before_the_log(tmp_path):
    job = tmp_path / "job"
    out = train("teacher=human", *TINY, f"hydra.run.dir={job}", python=["-c", NO_STARLETTE])
    assert one_line(out) == (
        "error: invalid config: teacher.name='human' needs the human extra (starlette not installed): "
        "pip install -e '.[human]'"
    )
    assert not job.exists()  # no failed log.mcap, no lock file, no train.log


def test_a_port_in_use_is_refused_before_the_folder_is_touched(tmp_path):
    job = tmp_path / "job"
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen(1)
        port = taken.getsockname()[1]
        line = one_line(train("teacher=human", f"teacher.port={port}", *TINY, f"hydra.run.dir={job}"))
    assert line.startswith(f"error: invalid config: teacher.port={port} cannot be bound on 127.0.0.1: "), line
    assert not job.exists()


def test_a_refused_job_of_a_sweep_leaves_no_job_folder(tmp_path):
    sweep = tmp_path / "sweep"
    out = train("-m", "train.lr=1e39", *TINY, f"hydra.sweep.dir={sweep}", "hydra.sweep.subdir=job")
    errors = [
        line for line in (out.stdout + out.stderr).splitlines() if "error" in line.lower()
    ]  # besides Hydra's "Launching"
    assert out.returncode == 2 and "Traceback" not in out.stderr, out.stdout + out.stderr
    assert errors == ["error: invalid config: train.lr=1e+39; allowed: a number in (0, 3.40282e+38]"]
    assert not (sweep / "job").exists()
