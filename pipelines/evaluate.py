"""`python -m pipelines.evaluate LOG`: play a policy saved in a run's log on fresh episodes.

Reads the log alone (`pbrl.job.artifacts`: nothing else in its folder is needed). Prints the mean and
standard deviation of the true return over N fresh episodes and, in model conditions, of the saved
return model's predicted return on those same episodes. `--video OUT.gif|OUT.mp4` draws the first
`--video-episodes` of them: Pendulum-xy through gymnasium's own `Pendulum-v1` renderer (reset with
the episode's seed and stepped with its actions, so it is the very same pendulum), Copy Memory as
an animated trace plot; written by imageio.

    python -m pipelines.evaluate runs/demo/log.mcap --episodes 100 --video demo.gif

Episodes that end early (gymnasium tasks) are drawn up to their own last step, and the saved model
predicts them with the padding masked, as the run did. What `--video` needs (imageio; pygame for
Pendulum-xy; imageio-ffmpeg for MP4) is checked before any episode is played. Errors are one line
(`analysis.cli`): a missing path, a folder without log.mcap, a file that is not an MCAP log.
"""

from __future__ import annotations

import argparse
import gc
import os
import sys
from importlib.util import find_spec
from pathlib import Path

import numpy as np

from analysis.commands.cli import Parser, UsageError, one_line_errors, positive
from pbrl import rng as rngs
from pbrl.job import artifacts
from pbrl.log.reader import read_metadata


def parser() -> argparse.ArgumentParser:
    p = Parser(
        prog="python -m pipelines.evaluate",
        description="Play a policy saved in a pbrl log on fresh episodes; print the true (and predicted) return.",
    )
    p.add_argument(
        "log", type=Path, help="a run's log.mcap (complete, or killed after a checkpoint), or its run folder"
    )
    p.add_argument("--episodes", type=positive, default=100, help="fresh episodes to play (default: 100)")
    p.add_argument("--seed", type=int, default=0, help="decides the episodes' reset seeds (default: 0)")
    p.add_argument(
        "--policy",
        default="best",
        help="`best` (highest selection signal) or a policy id of the kept population (default: best)",
    )
    p.add_argument("--generation", type=int, default=None, help="a checkpoint's generation (default: the last saved)")
    p.add_argument("--video", type=Path, default=None, help="write OUT.gif or OUT.mp4 of the first episodes")
    p.add_argument("--video-episodes", type=positive, default=1, help="episodes drawn in the video (default: 1)")
    p.add_argument(
        "--fps", type=positive, default=None, help="video frame rate (default: 30 for Pendulum-xy, 2 for Copy Memory)"
    )
    return p


def episode_seeds(seed: int, n: int) -> np.ndarray:
    """(n,) reset seeds, from the named stream `evaluate` of `seed`."""
    return rngs.reset_seeds(rngs.stream(seed, "evaluate"), n)


def frames(
    task: str, env_id: str, obs: np.ndarray, actions: np.ndarray, rewards: np.ndarray, seed: int
) -> list[np.ndarray]:
    """One episode as RGB frames (H, W, 3) uint8, one per step: obs (T, obs_dim), actions (T, act_dim)."""
    if task == "pendulum_xy":
        return pendulum_frames(actions, seed, obs)
    return trace_frames(obs, actions, rewards)


def pendulum_frames(actions: np.ndarray, seed: int, obs: np.ndarray | None = None) -> list[np.ndarray]:
    """gymnasium's Pendulum-v1 rgb_array frames of the episode with this reset seed and these actions
    (T, 1): a frame after the reset and after each step but the last. Checks on the way that
    gymnasium's pendulum is where ours was (obs (T, 2) = [cos θ, sin θ])."""
    import gymnasium as gym

    os.environ.setdefault("SDL_AUDIODRIVER", "dummy")  # pygame draws off screen; no sound, no display needed
    os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
    try:
        env = gym.make("Pendulum-v1", render_mode="rgb_array")
        state, _ = env.reset(seed=int(seed))
    except gym.error.DependencyNotInstalled as err:
        raise SystemExit(f"--video for Pendulum-xy needs pygame: pip install -e '.[video]' ({err})") from err
    out = []
    try:
        for t in range(actions.shape[0]):
            if obs is not None and not np.allclose(state[:2], obs[t], atol=1e-5):
                raise RuntimeError(f"gymnasium's Pendulum-v1 differs from the episode at step {t}")
            env.unwrapped.last_u = float(actions[t, 0])  # the torque arrow of the action taken in this frame
            out.append(np.asarray(env.render()).copy())
            state, *_ = env.step(actions[t].astype(np.float32))
    finally:
        env.close()
    return out


def trace_frames(obs: np.ndarray, actions: np.ndarray, rewards: np.ndarray) -> list[np.ndarray]:
    """Copy Memory: observation and action traces up to step t, one frame per step."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    steps = obs.shape[0]
    t = np.arange(steps)
    fig, ax = plt.subplots(figsize=(5, 3), dpi=80)
    lo = float(min(obs.min(), actions.min(), 0.0)) - 0.1
    hi = float(max(obs.max(), actions.max(), 1.0)) + 0.1
    (o_line,) = ax.plot([], [], "o-", color="tab:blue", label="observation O_t")
    (a_line,) = ax.plot([], [], "s-", color="tab:orange", label="action A_t")
    ax.set_xlim(-0.5, steps - 0.5)
    ax.set_ylim(lo, hi)
    ax.set_xlabel("step t")
    ax.set_ylabel("value")
    ax.legend(loc="upper right", fontsize=8)
    title = ax.set_title(f"step {steps - 1}: return so far -0.000", fontsize=9)  # its room, before the layout
    fig.tight_layout()
    out = []
    try:
        for k in range(steps):
            o_line.set_data(t[: k + 1], obs[: k + 1, 0])
            a_line.set_data(t[: k + 1], actions[: k + 1, 0])
            title.set_text(f"step {k}: return so far {rewards[: k + 1].sum(dtype=np.float64):.3f}")
            fig.canvas.draw()
            out.append(np.asarray(fig.canvas.buffer_rgba())[..., :3].copy())
    finally:
        plt.close(fig)
    return out


def write_video(path: Path, images: list[np.ndarray], fps: int, suffix: str | None = None) -> None:
    """GIF or MP4 by `suffix` (default: the path's own)."""
    try:
        import imageio.v3 as iio
    except ImportError as err:
        raise SystemExit("--video needs imageio: pip install -e '.[video]'") from err
    path.parent.mkdir(parents=True, exist_ok=True)
    suffix = (suffix or path.suffix).lower()
    try:
        if suffix == ".gif":
            # loop forever; Pillow would merge identical frames, which would break the one-frame-per-step count
            iio.imwrite(
                path, np.stack(images), extension=".gif", duration=1000.0 / fps, loop=0, optimize=False, disposal=2
            )
        elif suffix == ".mp4":
            try:
                iio.imwrite(path, np.stack(images), extension=".mp4", fps=fps, plugin="FFMPEG")
            except OSError:
                raise
            except Exception as err:  # no ffmpeg backend
                raise SystemExit(
                    f"--video {path}: mp4 needs imageio-ffmpeg (pip install imageio-ffmpeg); {type(err).__name__}: {err}"
                ) from err
        else:
            raise SystemExit(f"--video {path}: the file must end in .gif or .mp4")
    except (
        OSError
    ) as err:  # a full disk: imageio's writer, when collected, would fail its flush again and print a traceback
        code, cause = err.errno, err.strerror or str(err)
        hook, sys.unraisablehook = sys.unraisablehook, lambda _: None
        try:
            err.__traceback__ = None  # the frames holding the writer go now, quietly
            del err
            gc.collect()
        finally:
            sys.unraisablehook = hook
        raise OSError(code, cause, str(path)) from None


def video_needs(path: Path, task: str) -> str:
    """What `--video path` lacks on this machine for this task ("" when nothing): checked before playing."""
    if path.suffix.lower() not in (".gif", ".mp4"):
        return f"--video {path}: the file must end in .gif or .mp4"
    missing = [
        name
        for name, module in (("imageio", "imageio"), ("pygame", "pygame"))
        if (name == "imageio" or task == "pendulum_xy") and find_spec(module) is None
    ]
    if missing:
        return f"--video needs {' and '.join(missing)}: pip install -e '.[video]'"
    if path.suffix.lower() == ".mp4" and find_spec("imageio_ffmpeg") is None:
        return f"--video {path}: mp4 needs imageio-ffmpeg (pip install imageio-ffmpeg), or write a .gif"
    return ""


def log_path(path: Path) -> Path:
    """The log to read: `path`, or the log.mcap in a run folder; UsageError / LogError naming what is wrong."""
    if path.is_dir():
        if not (path / "log.mcap").is_file():
            raise UsageError(f"{path}: a folder without log.mcap; give a run's log.mcap")
        path = path / "log.mcap"
    elif not path.exists():
        raise FileNotFoundError(2, "no such file or folder", str(path))
    read_metadata(path)  # LogError: "not an MCAP file", or no pbrl metadata
    return path


@one_line_errors
def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    log = log_path(args.log)
    if args.video is not None and (problem := video_needs(args.video, read_metadata(log).get("task", ""))):
        raise UsageError(problem)
    try:
        art = artifacts.load(log, args.generation)
        policy = artifacts.policy_from(art, args.policy)
    except (artifacts.ArtifactError, ValueError) as err:
        raise UsageError(str(err)) from None
    seeds = episode_seeds(args.seed, args.episodes)
    eps = policy.play(seeds)
    returns = eps.returns
    print(
        f"{log}: policy {policy.policy_id} (generation {art.generation}, {art.meta['task']}, {art.meta['condition']})"
    )
    print(
        f"true return over {args.episodes} episodes (seed {args.seed}): {returns.mean():.4f} ± {returns.std(ddof=1) if args.episodes > 1 else 0.0:.4f} (mean ± sd)"
    )
    if art.model_state:
        predicted = artifacts.predict_returns(artifacts.model_from(art), *eps.features(artifacts.model_input_of(art)))
        sd = predicted.std(ddof=1) if args.episodes > 1 else 0.0
        r = (
            np.corrcoef(predicted, returns)[0, 1]
            if args.episodes > 2 and returns.std() > 0 and predicted.std() > 0
            else float("nan")
        )
        print(
            f"predicted return (the saved model): {predicted.mean():.4f} ± {sd:.4f} (mean ± sd); Pearson r with the true return {r:.3f}"
        )
    if args.video is not None:
        n = min(args.video_episodes, args.episodes)
        images = []
        for i in range(n):
            t = int(eps.lengths[i])  # the episode's own steps: the rows after it are padding
            images += frames(
                art.meta["task"], policy.env_id, eps.obs[i, :t], eps.actions[i, :t], eps.rewards[i, :t], int(seeds[i])
            )
        fps = args.fps or (30 if art.meta["task"] == "pendulum_xy" else 2)
        from analysis.commands.outputs import partial_file

        with partial_file(args.video) as tmp:
            write_video(tmp, images, fps, args.video.suffix)
        print(f"video: {n} episode(s), {len(images)} frames -> {args.video}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
