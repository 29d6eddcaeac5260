"""analysis.replay of a generic gymnasium task: traces per step, and the env's own frames of
episode 0 re-played from the log (CartPole has an rgb_array renderer)."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
from helpers import compose_run, messages
from test_analysis_replay import _read, _verify

from analysis.commands import replay
from pbrl.loop import run


@pytest.mark.slow
def test_replay_of_a_cartpole_run(tmp_path, capfd):
    pytest.importorskip("pygame", reason="CartPole's renderer needs pygame: pip install -e '.[render]'")
    cfg = compose_run(
        [
            "task=cartpole_positions",
            "condition=true_return",
            "task.population=4",
            "task.children=4",
            "eval.n_best=2",
            "task.max_steps=30",
            "budget.episodes=16",
            "seed=1",
        ]
    )
    run(cfg, tmp_path / "run")
    _, log = messages(tmp_path / "run" / "log.mcap")
    ep0 = [e for e in log["/episode"] if e["role"] == "eval" and e["generation"] == 1][0]
    out = tmp_path / "r.rrd"
    assert replay.main([str(tmp_path / "run" / "log.mcap"), "-o", str(out), "--generations", "1", "--no-progress"]) == 0
    _verify(out)
    rec_id, rows, timelines, _ = _read(out)
    assert rec_id == "cartpole_positions-true_return-seed1"
    base = "/eval/gen00001/ep0"
    for entity in ("observation/0", "observation/1", "action/0", "action/1", "reward"):
        assert rows[f"{base}/{entity}"] == ep0["steps"], entity
        assert "step" in timelines[f"{base}/{entity}"]
    assert rows[f"{base}/frame"] == ep0["steps"]  # one frame per step: the re-played states matched the log
    assert (
        "XDG_RUNTIME_DIR" not in capfd.readouterr().err
    )  # SDL's complaint, once per env, before SDL_VIDEODRIVER=dummy
    assert "/eval/gen00001/ep1/frame" not in rows  # frames for episode 0 only
    no_frames = tmp_path / "n.rrd"
    assert (
        replay.main(
            [
                str(tmp_path / "run" / "log.mcap"),
                "-o",
                str(no_frames),
                "--generations",
                "1",
                "--no-progress",
                "--no-frames",
            ]
        )
        == 0
    )
    assert f"{base}/frame" not in _read(no_frames)[1]
