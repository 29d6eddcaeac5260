"""Every command of analysis/ and pipelines/ (but pipelines.train, whose errors are Hydra's and
tests/pipelines/test_os_errors.py's) answers bad input with one line naming the problem and a
non-zero exit code: a missing path, an empty folder, a file that is not MCAP, invalid arguments,
a full disk."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
from helpers import mounted_tmpfs

from analysis.commands import export, label, replay, runs, variants
from analysis.report import command as report
from pipelines import evaluate, reproduce

ROOT = Path(__file__).resolve().parents[2]

# command -> argv with {path} (what it reads) and {out} (where it writes)
ARGS = {
    "report": (report.main, ["{path}", "-o", "{out}/report", "--no-progress", "--formats", "png"]),
    "replay": (replay.main, ["{path}", "-o", "{out}/replays", "--no-progress"]),
    "runs": (runs.main, ["{path}"]),
    "export": (export.main, ["{path}", "-o", "{out}/tables", "--no-progress"]),
    "variants": (variants.main, ["{path}", "--keys", "seed", "-o", "{out}/v.csv"]),
    "label": (label.main, ["{path}", "-o", "{out}/labels.mcap"]),
    "evaluate": (evaluate.main, ["{path}", "--episodes", "3"]),
    "reproduce": (reproduce.main, ["--report-only", "--sweep-dir", "{path}", "-o", "{out}/report"]),
}


def one_line(main, argv: list[str], capsys) -> str:
    """Run a command in this process; assert exit code 2 and one line on stderr; return the line."""
    try:
        code = main(argv)
    except SystemExit as stop:  # argparse's errors
        code = stop.code
    err = [line for line in capsys.readouterr().err.splitlines() if line.strip()]
    assert code == 2 and len(err) == 1 and err[0].startswith("error: "), (code, err)
    return err[0]


def _argv(name: str, path, out) -> tuple:
    main, argv = ARGS[name]
    return main, [a.format(path=path, out=out) for a in argv]


@pytest.mark.parametrize("name", sorted(ARGS))
def test_a_missing_path(name, tmp_path, capsys):
    main, argv = _argv(name, tmp_path / "nope", tmp_path)
    assert str(tmp_path / "nope") in one_line(main, argv, capsys)


@pytest.mark.parametrize("name", sorted(set(ARGS) - {"reproduce"}))
def test_an_empty_folder(name, tmp_path, capsys):
    (tmp_path / "empty").mkdir()
    main, argv = _argv(name, tmp_path / "empty", tmp_path)
    line = one_line(main, argv, capsys)
    assert str(tmp_path / "empty") in line and "log.mcap" in line
    assert not (tmp_path / "report" / "report.md").exists()  # the report of nothing is not written


@pytest.mark.slow
def test_reproduce_report_only_on_an_empty_folder(tmp_path, capfd):
    (tmp_path / "empty").mkdir()
    code = reproduce.main(["--report-only", "--sweep-dir", str(tmp_path / "empty"), "-o", str(tmp_path / "out")])
    err = [line for line in capfd.readouterr().err.splitlines() if line.strip()]
    assert code == 2 and len(err) == 1 and "no log.mcap" in err[0], err  # the report's own line, nothing after it


@pytest.mark.parametrize("name", sorted(set(ARGS) - {"reproduce"}))
def test_a_file_that_is_not_mcap(name, tmp_path, capsys):
    notes = tmp_path / "notes.txt"
    notes.write_text("my notes on the runs\n")
    main, argv = _argv(name, notes, tmp_path)
    line = one_line(main, argv, capsys)
    assert str(notes) in line and "not an MCAP file" in line


@pytest.mark.parametrize(
    "name,extra,word",
    [
        ("report", ["--bins", "0"], "--bins"),
        ("report", ["--dpi", "0"], "--dpi"),
        ("report", ["--formats", "xyz"], "xyz"),
        ("report", ["--level", "foo"], "--level"),
        ("report", ["--smooth", "0"], "--smooth"),
        ("report", ["--final-generations", "x"], "--final-generations"),
        ("replay", ["--count", "0"], "--count"),
        ("replay", ["--timeline", "nope"], "--timeline"),
        ("runs", ["--bogus"], "--bogus"),
        ("export", ["--format", "xml"], "--format"),
        ("variants", ["--episodes", "-1"], "--episodes"),
        ("label", ["--n", "0"], "--n"),
        ("evaluate", ["--episodes", "0"], "--episodes"),
        ("reproduce", ["--launcher", "nope"], "--launcher"),
    ],
)
def test_invalid_arguments(name, extra, word, runs_dir, tmp_path, capsys):
    main, argv = _argv(
        name, runs_dir / "copy_memory" / "true_return" / "seed1" / ("log.mcap" if name == "evaluate" else ""), tmp_path
    )
    assert word in one_line(main, [*argv, *extra], capsys)
    assert not (tmp_path / "report").exists() and not (tmp_path / "tables").exists()  # refused before any output


@pytest.fixture
def full_disk(tmp_path):
    with mounted_tmpfs(tmp_path / "full", "64k") as mnt:
        with open(mnt / "filler", "wb", buffering=0) as f:  # all of it taken, so even a small CSV finds no room
            try:
                while f.write(b"\0" * 4096):
                    pass
            except OSError:
                pass
        yield mnt


@pytest.mark.slow
@pytest.mark.filterwarnings(
    "error::pytest.PytestUnraisableExceptionWarning"
)  # a writer failing again when collected prints a traceback
@pytest.mark.parametrize("name", ["report", "replay", "export", "variants", "evaluate"])
def test_a_full_disk(name, runs_dir, full_disk, capsys):
    src = runs_dir / "copy_memory" / "return_model" / "seed1"
    main, argv = _argv(name, src / "log.mcap" if name == "evaluate" else src, full_disk)
    if name == "evaluate":
        argv += ["--video", str(full_disk / "best.gif")]
    line = one_line(main, argv, capsys)
    assert "No space left on device [ENOSPC]" in line and str(full_disk) in line
    left = [p for p in full_disk.rglob("*") if p.is_file() and p.name != "filler"]
    assert not left, left  # nothing half-written stays behind


@pytest.mark.slow
def test_no_traceback_from_a_real_process(tmp_path):
    """The same through `python -m`, for two commands, as a user sees them."""
    for cmd in (
        ["analysis.report", str(tmp_path / "nope"), "-o", str(tmp_path / "o")],
        ["pipelines.evaluate", str(ROOT / "README.md")],
    ):
        res = subprocess.run([sys.executable, "-m", *cmd], cwd=ROOT, capture_output=True, text=True, timeout=300)
        lines = [line for line in res.stderr.splitlines() if line.strip()]
        assert res.returncode == 2 and len(lines) == 1 and "Traceback" not in res.stderr, res.stderr
