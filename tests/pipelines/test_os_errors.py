"""Every OS error on the job directory is one line naming the path and the cause, exit code 2, no
traceback; after the fault is gone, the same command resumes to the uninterrupted log."""

from __future__ import annotations

import subprocess
from pathlib import Path

import pytest
from fault_server import reference_run, serving
from helpers import messages, mounted_tmpfs

pytestmark = pytest.mark.slow  # runs against a full disk, a size limit, a read-only mount, then resumed

ARGS = [
    "task=copy_memory",
    "condition=return_model",
    "budget.episodes=1280",
    "seed=6",
    "checkpoint.every=1",
    "log.progress=false",
]
LEFTOVERS = ("checkpoint.pt", "checkpoint.pt.tmp", "log.resume.mcap", "log.resume.prev.mcap")


@pytest.fixture(scope="module")
def server():
    with serving(ARGS) as s:
        yield s


@pytest.fixture(scope="module")
def reference(server, tmp_path_factory):
    log = reference_run(server, tmp_path_factory.mktemp("reference"))
    return messages(log)[1], log.stat().st_size


def _one_line_error(server, job: Path, out: Path, plan: dict | None = None) -> str:
    code = server.wait(server.start(job, out, plan))
    text = out.read_text()
    lines = [line for line in text.splitlines() if line.strip()]
    assert code == 2 and "Traceback" not in text and "Error executing job" not in text, (
        text
    )  # Hydra's own line: not a second one
    errors = [line for line in lines if line.startswith("error: ")]
    assert len(errors) == 1, text
    return errors[0]


def _resumes_to_reference(server, job: Path, out: Path, reference) -> None:
    code = server.wait(server.start(job, out))
    assert code == 0, out.read_text()
    scan, got = messages(job / "log.mcap")
    assert scan.complete and got == reference[0]
    assert not [n for n in LEFTOVERS if (job / n).exists()]


def test_run_directory_that_is_a_file(server, tmp_path):
    (tmp_path / "f").write_text("keep")
    line = _one_line_error(server, tmp_path / "f", tmp_path / "out.txt")
    assert line.startswith(f"error: {tmp_path / 'f'}: ") and "is a file, not a directory" in line
    line = _one_line_error(server, tmp_path / "f" / "sub", tmp_path / "out2.txt")
    assert f"{tmp_path / 'f'}" in line and "[ENOTDIR]" in line
    assert (tmp_path / "f").read_text() == "keep"


def test_name_too_long(server, tmp_path):
    line = _one_line_error(server, tmp_path / ("x" * 300), tmp_path / "out.txt")
    assert "x" * 300 in line and "[ENAMETOOLONG]" in line


def test_file_size_limit_then_resume(server, reference, tmp_path):
    job = tmp_path / "job"
    line = _one_line_error(server, job, tmp_path / "out.txt", {"fsize": reference[1] // 2})
    assert line.startswith(f"error: {job}") and "File too large [EFBIG]" in line
    _resumes_to_reference(server, job, tmp_path / "out2.txt", reference)


@pytest.fixture
def tmpfs(tmp_path):
    with mounted_tmpfs(tmp_path / "mnt", "64m") as mnt:
        yield mnt


def _remount(mnt: Path, options: str) -> None:
    subprocess.run(["mount", "-o", f"remount,{options}", str(mnt)], check=True, capture_output=True)


def test_full_disk_then_free_space_and_resume(server, reference, tmpfs, tmp_path):
    _remount(tmpfs, f"size={max(reference[1] // 2, 64 << 10)}")
    job = tmpfs / "job"
    line = _one_line_error(server, job, tmp_path / "out.txt")
    assert line.startswith(f"error: {job}") and "No space left on device [ENOSPC]" in line
    _remount(tmpfs, "size=64m")
    _resumes_to_reference(server, job, tmp_path / "out2.txt", reference)


def test_read_only_directory_then_resume(server, reference, tmpfs, tmp_path):
    job = tmpfs / "job"
    assert (
        server.wait(server.start(job, tmp_path / "killed.txt", {"at": "checkpoint", "nth": 5, "when": "after"})) == -9
    )
    before = {p.name: p.read_bytes() for p in job.iterdir() if p.is_file()}
    _remount(tmpfs, "ro")
    line = _one_line_error(server, job, tmp_path / "out.txt")
    assert f"{job}" in line and "Read-only file system [EROFS]" in line
    _remount(tmpfs, "rw")
    assert {p.name: p.read_bytes() for p in job.iterdir() if p.is_file()} == before
    _resumes_to_reference(server, job, tmp_path / "out2.txt", reference)
