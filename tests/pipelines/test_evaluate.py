"""pipelines.evaluate: a saved policy replayed from the log alone, with a video."""

from __future__ import annotations

import shutil

import numpy as np
import pytest
from helpers import compose_run

from pbrl.job import artifacts
from pbrl.loop import run
from pbrl.models import model_input
from pipelines import evaluate


@pytest.fixture(scope="module")
def log_only(tmp_path_factory):
    """A Copy Memory return-model log, alone in a folder (no .hydra, no checkpoint)."""
    out = tmp_path_factory.mktemp("evaluate")
    run(compose_run(["task=copy_memory", "condition=return_model", "budget.episodes=96", "seed=4"]), out / "run")
    shutil.copy(out / "run" / "log.mcap", out / "log.mcap")
    shutil.rmtree(out / "run")
    return out / "log.mcap"


@pytest.mark.slow
def test_evaluate_prints_true_and_predicted_returns_and_writes_a_gif(log_only, tmp_path, capsys):
    iio = pytest.importorskip("imageio.v3")
    gif = tmp_path / "best.gif"
    assert (
        evaluate.main(
            [
                str(log_only),
                "--episodes",
                "5",
                "--seed",
                "7",
                "--video",
                str(gif),
                "--video-episodes",
                "2",
                "--fps",
                "5",
            ]
        )
        == 0
    )
    out = capsys.readouterr().out
    # The expectation, computed here from the saved arrays: the same seeds, the batched rollout, the model.
    art = artifacts.load(log_only)
    eps = artifacts.policy_from(art).play(evaluate.episode_seeds(7, 5))
    assert f"{eps.returns.mean():.4f} ± {eps.returns.std(ddof=1):.4f}" in out
    predicted = artifacts.predict_returns(
        artifacts.model_from(art), *model_input.of_episodes(artifacts.model_input_of(art), eps)
    )
    assert f"{predicted.mean():.4f} ± {predicted.std(ddof=1):.4f}" in out
    frames = iio.imread(gif, index=None)
    assert frames.shape[0] == 2 * 7  # one frame per step of each drawn episode
    assert frames.shape[-1] in (3, 4) and frames.std() > 0


def test_pendulum_frames_come_from_gymnasiums_renderer(tmp_path):
    pytest.importorskip("pygame")
    run(compose_run(["task=pendulum_xy", "condition=true_return", "budget.episodes=32", "seed=1"]), tmp_path)
    policy = artifacts.load_policy(tmp_path / "log.mcap")
    eps = policy.play([11])
    frames = evaluate.pendulum_frames(eps.actions[0][:5], 11, eps.obs[0][:5])  # checks gymnasium's pendulum is ours
    assert len(frames) == 5 and frames[0].shape == (500, 500, 3) and frames[0].dtype == np.uint8


def test_bad_requests(log_only, capsys):
    assert evaluate.main([str(log_only), "--policy", "999999"]) == 2
    assert "no policy 999999" in capsys.readouterr().err
    assert evaluate.main([str(log_only), "--video", "x.avi"]) == 2
    assert evaluate.main([str(log_only.parent / "missing.mcap")]) == 2


@pytest.fixture(scope="module")
def cartpole(tmp_path_factory):
    """A CartPole return-model log, whose episodes end when the pole falls (most well before 500 steps)."""
    pytest.importorskip("pygame")
    out = tmp_path_factory.mktemp("cartpole")
    run(
        compose_run(
            [
                "task=cartpole_positions",
                "task.population=4",
                "task.children=4",
                "eval.n_best=2",
                "budget.episodes=16",
                "seed=2",
            ]
        ),
        out,
    )
    return out / "log.mcap"


@pytest.mark.slow
def test_a_gif_of_an_early_ending_episode_stops_at_its_end(cartpole, tmp_path, capsys):
    iio = pytest.importorskip("imageio.v3")
    gif = tmp_path / "cart.gif"
    assert (
        evaluate.main([str(cartpole.parent), "--episodes", "3", "--video", str(gif), "--video-episodes", "2"]) == 0
    )  # a run folder names its log
    eps = artifacts.load_policy(cartpole).play(evaluate.episode_seeds(0, 3))
    assert (eps.lengths[:2] < 500).all()  # the case at hand: episodes that end before CartPole's 500 steps
    assert iio.imread(gif, index=None).shape[0] == int(eps.lengths[:2].sum())  # not 2 x 500 padded frames
    # the saved model predicts with the padding masked, as selection did
    art = artifacts.load(cartpole)
    features, lengths = model_input.of_episodes(
        artifacts.model_input_of(art), eps
    )  # the log's model input, with the episodes' own lengths
    assert (lengths[:2] < features.shape[1]).all()
    masked = artifacts.predict_returns(artifacts.model_from(art), features, lengths)
    assert f"{masked.mean():.4f} ± {masked.std(ddof=1):.4f}" in capsys.readouterr().out


def test_video_needs_are_checked_before_any_episode_is_played(log_only, tmp_path, capsys, monkeypatch):
    def never(*a, **k):
        raise AssertionError("episodes were played before the video's extra was checked")

    monkeypatch.setattr(artifacts.Policy, "play", never)
    real = evaluate.find_spec
    monkeypatch.setattr(
        evaluate, "find_spec", lambda name: None if name in ("imageio", "imageio_ffmpeg") else real(name)
    )
    assert evaluate.main([str(log_only), "--video", str(tmp_path / "x.gif")]) == 2
    assert "--video needs imageio: pip install -e '.[video]'" in capsys.readouterr().err
    monkeypatch.setattr(evaluate, "find_spec", lambda name: None if name == "imageio_ffmpeg" else real(name))
    assert evaluate.main([str(log_only), "--video", str(tmp_path / "x.mp4")]) == 2
    assert "mp4 needs imageio-ffmpeg" in capsys.readouterr().err
    assert not list(tmp_path.iterdir())
