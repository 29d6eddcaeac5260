"""analysis.replay and analysis.selection: the --generations syntax; the .rrd passes `rerun rrd
verify` and reads back with the expected recording id, entities, timelines and row counts."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np
import pytest
import rerun.chunk

from analysis.commands import replay, selection
from analysis.tables.load import load_run

ROOT = Path(__file__).resolve().parents[2]
RERUN = shutil.which("rerun") or str(Path(sys.executable).with_name("rerun"))


def test_selection_syntax():
    gens = list(range(1000))
    assert selection.select("0,10,100", gens) == [0, 10, 100]
    assert selection.select("::50", gens) == list(range(0, 1000, 50))
    assert selection.select("last", gens) == [999]
    assert selection.select("-1,first", gens) == [0, 999]
    assert selection.select("-3:", gens) == [997, 998, 999]
    assert selection.select("900:1000:40,5", gens) == [5, 900, 940, 980]
    auto = selection.select(None, gens)
    assert len(auto) == selection.DEFAULT_COUNT and auto[0] == 0 and auto[-1] == 999
    assert selection.select("auto", list(range(5))) == [0, 1, 2, 3, 4]
    assert len(selection.select("all", gens)) == 1000
    for bad in ("1000", "x", "::0", "1:2:3:4", "-1001"):
        with pytest.raises(ValueError, match="--generations"):
            selection.select(bad, gens)


def _read(path: Path) -> tuple[str, dict[str, int], dict[str, set[str]], int]:
    """(recording id, non-static rows per entity, timelines per entity, blueprint chunks) of an .rrd."""
    reader = rerun.chunk.RrdReader(path)
    (recording,) = reader.recordings()
    rows: dict[str, int] = defaultdict(int)
    timelines: dict[str, set[str]] = defaultdict(set)
    for chunk in reader.stream(store=recording).collect().stream().to_chunks():
        if not chunk.is_static:
            rows[chunk.entity_path] += chunk.num_rows
            timelines[chunk.entity_path].update(chunk.timeline_names)
    blueprint_chunks = sum(len(reader.stream(store=b).collect().stream().to_chunks()) for b in reader.blueprints())
    return recording.recording_id, dict(rows), dict(timelines), blueprint_chunks


def _verify(path: Path) -> None:
    res = subprocess.run(
        [RERUN, "rrd", "verify", str(path)],
        capture_output=True,
        text=True,
        timeout=120,
        env={**os.environ, "RERUN_ANALYTICS": "false"},
    )
    assert res.returncode == 0, res.stdout + res.stderr


def test_pendulum_replay(runs_dir, tmp_path):
    log = runs_dir / "pendulum_xy" / "return_model" / "seed1" / "log.mcap"
    out = tmp_path / "pendulum.rrd"
    assert replay.main([str(log), "-o", str(out), "--generations", "0,last", "--no-progress"]) == 0
    _verify(out)
    run = load_run(log)
    n_gen, steps = len(run.tables["generations"]), 200
    rec_id, rows, timelines, blueprint = _read(out)
    assert rec_id == "pendulum_xy-return_model-seed1"
    for entity in ("mean_best8", "loss", "accuracy", "preference_rate"):
        assert rows[f"/metrics/{entity}"] == n_gen
        assert {"generation", "episode", "training_episodes"} <= timelines[f"/metrics/{entity}"]
    drawn = sorted({e.split("/")[2] for e in rows if e.startswith("/eval/")})
    assert drawn == ["gen00000", f"gen{n_gen - 1:05d}"]
    for g in drawn:
        for slot in range(8):
            assert rows[f"/eval/{g}/ep{slot}"] == steps and rows[f"/eval/{g}/ep{slot}/bob"] == steps
            assert {"step", "generation", "episode"} <= timelines[f"/eval/{g}/ep{slot}"]
    assert rows["/preferences"] == len(run.tables["preferences"]) > 0
    assert blueprint > 0


def test_pendulum_strips_follow_the_observations(runs_dir, tmp_path):
    """The bob of the first eval episode sits at (-sin θ, -cos θ) for the logged [cos θ, sin θ]."""
    log = runs_dir / "pendulum_xy" / "return_model" / "seed1" / "log.mcap"
    run, gens = replay.read_run(log, None, "0", 20, progress=False)
    out = replay.write_recording(run, gens, tmp_path / "p.rrd")
    reader = rerun.chunk.RrdReader(out)
    chunk = next(
        c
        for c in reader.stream(store=reader.recordings()[0]).collect().stream().to_chunks()
        if c.entity_path == "/eval/gen00000/ep0/bob" and not c.is_static
    )
    batch = chunk.to_record_batch()
    positions = np.array(batch.column("Points2D:positions").to_pylist()).reshape(-1, 2)
    eps = run.tables["episodes"]
    first = eps[(eps["role"] == "eval") & (eps["generation"] == 0)].sort_values("episode").iloc[0]
    cos, sin = first["observations"][:, 0], first["observations"][:, 1]
    np.testing.assert_allclose(positions, np.stack([-sin, -cos], axis=1), atol=1e-6)


@pytest.mark.slow
def test_folder_replay_writes_one_file_per_run(runs_dir, tmp_path):
    out = tmp_path / "rrds"
    assert replay.main([str(runs_dir / "copy_memory"), "-o", str(out), "--generations", "::5", "--no-progress"]) == 0
    files = sorted(p.name for p in out.glob("*.rrd"))
    assert files == sorted(
        f"copy_memory-{c}-seed{s}.rrd"
        for c, s in [
            ("return_model", 1),
            ("return_model", 2),
            ("reward_model", 1),
            ("reward_model", 2),
            ("true_return", 1),
            ("no_memory", 1),
        ]
    )
    path = out / "copy_memory-true_return-seed1.rrd"
    _verify(path)
    rec_id, rows, _, _ = _read(path)
    assert rec_id == "copy_memory-true_return-seed1"
    assert rows["/metrics/mean_best8"] == 20 and "/metrics/loss" not in rows and "/preferences" not in rows
    gens = sorted({e.split("/")[2] for e in rows if e.startswith("/eval/")})
    assert gens == [f"gen{g:05d}" for g in range(0, 20, 5)]
    assert rows["/eval/gen00005/ep7/observation"] == 7 and rows["/eval/gen00005/ep7/action"] == 7
    # several runs need a folder, not a file name
    assert replay.main([str(runs_dir / "copy_memory"), "-o", str(tmp_path / "x.rrd"), "--no-progress"]) == 2
    assert not (tmp_path / "x.rrd").exists()


@pytest.mark.slow
def test_help_documents_every_option():
    res = subprocess.run(
        [sys.executable, "-m", "analysis.replay", "--help"], cwd=ROOT, capture_output=True, text=True, timeout=60
    )
    assert res.returncode == 0
    text = " ".join(res.stdout.split())
    for action in replay.parser()._actions:
        for opt in action.option_strings:
            assert opt in res.stdout
        assert action.help in text or action.dest == "help"
    for word in ("::50", "last", ".rrd", "step"):
        assert word in text
