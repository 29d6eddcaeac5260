"""Issue 28, case 3: bytes after a complete log (zeros, a second magic) are damage that every tool names
the same way, "complete log followed by N bytes"; none gives a traceback, and a worker's exception
comes back as its run's one-line status, never a broken pool."""

from __future__ import annotations

import pytest
from helpers import compose_run

from analysis.commands import export, replay, runs
from analysis.report import command as report
from analysis.tables import dataset
from pbrl.log.reader import scan_log, summary_problems
from pbrl.loop import run

TAILS = {"zeros": b"\0" * 100, "magic": b"\x89MCAP0\r\n"}


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    root = tmp_path_factory.mktemp("trailing")
    run(compose_run(["budget.episodes=64", "seed=0"]), root / "good")
    data = (root / "good" / "log.mcap").read_bytes()
    for name, tail in TAILS.items():
        (root / name).mkdir()
        (root / name / "log.mcap").write_bytes(data + tail)
    return root


def words(name: str) -> str:
    return f"complete log followed by {len(TAILS[name])} bytes"


@pytest.mark.parametrize("name", sorted(TAILS))
def test_the_reader_and_the_summary_name_it(folder, name):
    scan = scan_log(folder / name / "log.mcap")
    assert not scan.complete and words(name) in scan.damage
    assert summary_problems(folder / name / "log.mcap") == words(name)


def test_every_tool_names_it(folder, tmp_path, capsys):
    assert report.main([str(folder), "-o", str(tmp_path / "r"), "--no-cache", "--formats", "png"]) == 0
    err = capsys.readouterr().err
    assert all(words(n) in err for n in TAILS)
    for verify in ([], ["--verify"]):
        assert runs.main([str(folder), "--csv", *verify]) == 0
        out = capsys.readouterr().out
        for n in TAILS:
            line = next(x for x in out.splitlines() if x.startswith(f"{n}/log.mcap"))
            assert ",damaged," in line and words(n) in line
    assert export.main([str(folder), "-o", str(tmp_path / "e"), "--no-cache"]) == 0
    err = capsys.readouterr().err
    assert all(words(n) in err for n in TAILS)
    for n in TAILS:
        assert replay.main([str(folder / n / "log.mcap"), "-o", str(tmp_path / f"{n}.rrd"), "--no-progress"]) == 0
        assert words(n) in capsys.readouterr().err


def test_a_workers_exception_is_its_runs_status(folder, monkeypatch):
    def broken(*args, **kwargs):
        raise KeyError("boom")

    monkeypatch.setattr(dataset, "load_run", broken)
    ds = dataset.load_dir(folder, progress=False, cache=None, jobs=1)
    assert not ds.runs and len(ds.bad) == 3
    assert all(b.reason.endswith("unreadable (KeyError: 'boom')") for b in ds.bad)
