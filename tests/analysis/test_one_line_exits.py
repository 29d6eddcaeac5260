"""Issue 28, case 6: one line for every way a command can end early: Ctrl-C (exit 130), a closed pipe
(silent), bad label arguments, a missing `human` extra, and a report into another tool's folder."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from helpers import compose_run

from analysis.commands import export, label
from analysis.report import command as report
from pbrl.loop import run

ROOT = Path(__file__).resolve().parents[2]
ENV = {**os.environ, "PYTHONPATH": str(ROOT)}


@pytest.fixture(scope="module")
def logs(tmp_path_factory):
    root = tmp_path_factory.mktemp("exits")
    for seed in range(3):
        run(compose_run(["budget.episodes=64", f"seed={seed}"]), root / f"r{seed}")
    return root


def test_runs_into_a_closed_pipe_is_silent(logs):
    cmd = f"{sys.executable} -m analysis.runs {logs} | head -c 1 >/dev/null"
    for _ in range(3):
        result = subprocess.run(["bash", "-c", cmd], env=ENV, capture_output=True, text=True)
        assert result.stderr == ""


def test_ctrl_c_in_a_report_is_one_line_and_exit_130(logs, tmp_path):
    """Ctrl-C at a terminal signals the whole process group: the report and its reading workers."""
    code = (
        "import sys, analysis.report.command as c, analysis.tables.dataset as dataset\n"
        "def slow(*a, **k):\n    import time; print('reading', flush=True); time.sleep(60)\n"
        "dataset.load_run = slow\n"
        f"sys.exit(c.main([{str(logs)!r}, '-o', {str(tmp_path / 'out')!r}, '--no-cache', '--no-progress']))\n"
    )
    p = subprocess.Popen(
        [sys.executable, "-c", code],
        env=ENV,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )
    assert p.stdout.read(7) == "reading"
    time.sleep(0.5)
    os.killpg(p.pid, signal.SIGINT)
    _, err = p.communicate(timeout=60)
    assert p.returncode == 130
    assert err.strip().splitlines() == ["error: interrupted (Ctrl-C); no output was replaced"]


@pytest.mark.parametrize(
    "args, words",
    [
        (["--seed", "-1"], "argument --seed: -1 must be an integer in [0, "),
        (["--port", "99999"], "argument --port: 99999 must be an integer in [0, 65535]"),
        (["--port", "-5"], "argument --port: -5 must be an integer in [0, 65535]"),
        (["--n", "100000000"], "argument --n: 100000000 must be an integer in [1, 100000]"),
    ],
)
def test_bad_label_arguments_are_one_line(logs, tmp_path, capsys, args, words):
    with pytest.raises(SystemExit) as exit_:
        label.main([str(logs), "-o", str(tmp_path / "l.mcap"), *args])
    assert exit_.value.code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and words in err


def test_label_without_the_human_extra_is_one_line(logs, tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "pbrl.feedback.human.server", None)
    assert label.main([str(logs), "-o", str(tmp_path / "l.mcap")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: analysis.label needs the human extra") and err.count("\n") == 1


def test_a_report_never_deletes_an_exports_files(logs, tmp_path, capsys):
    out = tmp_path / "shared"
    assert export.main([str(logs), "-o", str(out), "--no-cache"]) == 0
    before = sorted(p.name for p in out.iterdir())
    assert any(name.endswith(".parquet") for name in before)
    assert report.main([str(logs), "-o", str(out), "--no-cache", "--formats", "png"]) == 2
    assert "holds the output of analysis.export" in capsys.readouterr().err
    assert sorted(p.name for p in out.iterdir()) == before
