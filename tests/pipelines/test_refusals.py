"""A refused run changes nothing in its folder, and says why in one line: a complete log of another
config, a lock held by another process, an OS error; in a single run and in a multirun, where no
job rewrites another's folder and the sweep's other jobs still run."""

from __future__ import annotations

import os
import resource
import socket
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
TINY = ["task=copy_memory", "condition=true_return", "log.progress=false"]
HOLD = "import sys, time; from pbrl.job.lock import JobLock; l = JobLock(sys.argv[1]).acquire(); print('held', flush=True); time.sleep(3600)"

pytestmark = pytest.mark.slow


def train(*args: str, limit_file_size: int | None = None) -> subprocess.CompletedProcess:
    def limit():
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit_file_size, limit_file_size))

    return subprocess.run(
        [sys.executable, "-m", "pipelines.train", *args],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=600,
        preexec_fn=limit if limit_file_size else None,
    )


def snapshot(folder: Path) -> dict[str, tuple[bytes, int]]:
    """Every file's bytes and mtime, except the lock file (which names its last holder)."""
    return {
        str(p.relative_to(folder)): (p.read_bytes(), p.stat().st_mtime_ns)
        for p in sorted(folder.rglob("*"))
        if p.is_file() and p.name != ".pbrl.lock"
    }


def error_lines(out: subprocess.CompletedProcess) -> list[str]:
    """The lines that report an error (other lines on stderr, e.g. a library's warning, are not the error's)."""
    text = out.stdout + out.stderr
    assert "Traceback" not in text and "Error executing job" not in text, text
    lines = [line for line in text.splitlines() if line.startswith("error: ")]
    assert lines, text
    return lines


def test_a_run_refused_for_another_config_leaves_its_folder_as_it_was(tmp_path):
    job = tmp_path / "job"
    assert train(*TINY, "budget.episodes=32", f"hydra.run.dir={job}").returncode == 0
    before = snapshot(job)
    assert {".hydra/config.yaml", ".hydra/overrides.yaml", "log.mcap", "train.log"} <= set(before)
    out = train(*TINY, "budget.episodes=64", f"hydra.run.dir={job}")
    assert out.returncode == 2
    assert error_lines(out) == [
        f"error: {job}/log.mcap is complete but was made with another config (differs in budget.episodes); "
        "use another job directory (hydra.sweep.dir / hydra.run.dir) or the config it was made with"
    ]
    assert snapshot(job) == before  # .hydra/ and train.log included


def test_a_run_refused_by_the_lock_leaves_the_folder_and_names_the_holder(tmp_path):
    job = tmp_path / "job"
    assert train(*TINY, "budget.episodes=32", f"hydra.run.dir={job}").returncode == 0
    (job / "log.mcap").unlink()  # not complete: a second process would resume it, were the folder free
    before = snapshot(job)
    holder = subprocess.Popen(
        [sys.executable, "-c", HOLD, str(job)],
        stdout=subprocess.PIPE,
        text=True,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
    )
    try:
        assert holder.stdout.readline().strip() == "held"
        for args in ([f"hydra.run.dir={job}"], ["-m", f"hydra.sweep.dir={tmp_path}", "hydra.sweep.subdir=job"]):
            out = train(*args, *TINY, "budget.episodes=32")  # -m before the overrides
            assert out.returncode == 2, out.stdout + out.stderr
            lines = error_lines(out)
            assert len(lines) == 1, out.stdout + out.stderr
            line = lines[0]
            assert line.startswith(
                f"error: {job}: job directory is in use by pid {holder.pid} on {socket.gethostname()}, started "
            )
            assert "?" not in line and line.endswith("; nothing was touched")
            assert snapshot(job) == before
    finally:
        holder.kill()
        holder.wait(timeout=60)


def test_in_a_multirun_a_refused_job_does_not_rewrite_anothers_folder_and_the_sweep_goes_on(tmp_path):
    """Two jobs share a folder: the second is refused (the first's complete log has another budget);
    the folder keeps the first's .hydra/; a third job in its own folder still runs; exit code 2."""
    sweep = tmp_path / "sweep"
    out = train(
        "-m", *TINY, "seed=0,1", "budget.episodes=32,64", f"hydra.sweep.dir={sweep}", "hydra.sweep.subdir=seed${seed}"
    )
    # jobs in Hydra's order: (seed0, 32), (seed0, 64) refused, (seed1, 32), (seed1, 64) refused
    assert out.returncode == 2
    lines = error_lines(out)
    assert len(lines) == 2 and all(
        line.startswith("error: ") and "differs in budget.episodes" in line for line in lines
    ), lines
    for seed in (0, 1):
        overrides = (sweep / f"seed{seed}" / ".hydra" / "overrides.yaml").read_text()
        assert "budget.episodes=32" in overrides and "budget.episodes=64" not in overrides


def test_os_errors_inside_multirun_jobs_are_one_line_each(tmp_path):
    """A file-size limit makes each job's log write fail (EFBIG) inside the job: one line per job,
    no "Error executing job", no traceback, and exit code 2 once the sweep's jobs have run."""
    sweep = tmp_path / "sweep"
    out = train(
        "-m",
        "task=copy_memory",
        "condition=return_model",
        "seed=0,1",
        "budget.episodes=6400",
        "log.progress=false",
        f"hydra.sweep.dir={sweep}",
        limit_file_size=200_000,
    )
    assert out.returncode == 2
    lines = error_lines(out)
    assert len(lines) == 2 and all(
        line.startswith(f"error: {sweep}/copy_memory/return_model/seed") and line.endswith("[EFBIG]") for line in lines
    ), lines
