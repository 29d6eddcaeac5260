"""The Rerun view of an eval episode of a generic gymnasium task (`task.env_id`), beside
`pbrl.viz.viewer`'s drawings of the built-in tasks.

Entities under eval/gen<G>/ep<i>, one row per step on the `step` timeline:
    observation/<j>   the j-th observed value (after task.observe), a scalar trace
    action/<j>        the j-th action value (Discrete: the one-hot entry of action j)
    reward            R_{t+1}
    frame             (the replay only, episode 0 of each drawn generation, when the env has an
                      rgb_array renderer) the env's own picture of the step: the episode re-played
                      from its reset seed with its logged actions, kept only while the re-played
                      observations equal the logged ones
"""

from __future__ import annotations

import warnings

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

FRAME_HEIGHT = 200  # frames are shrunk by an integer stride to at most this many rows, JPEG-encoded
JPEG_QUALITY = 75


def send_episode(
    rec: rr.RecordingStream, entity: str, indexes: list, obs: np.ndarray, act: np.ndarray, rewards: np.ndarray | None
) -> None:
    """obs (T, obs_dim), act (T, act_dim), rewards (T,) or None, as scalar traces under entity."""
    for name, values in (("observation", obs), ("action", act)):
        for j in range(values.shape[1]):
            rec.send_columns(
                f"{entity}/{name}/{j}",
                indexes=indexes,
                columns=rr.Scalars.columns(scalars=values[:, j].astype(np.float64)),
            )
    if rewards is not None:
        rec.send_columns(
            f"{entity}/reward",
            indexes=indexes,
            columns=rr.Scalars.columns(scalars=np.asarray(rewards, dtype=np.float64)),
        )


def tab(origin: str, name: str) -> rrb.Container:
    """One generation's tab: observation, action and reward traces of its episodes, and the frames."""
    return rrb.Horizontal(
        rrb.Vertical(
            rrb.TimeSeriesView(origin=origin, contents=["+ $origin/*/observation/**"], name="observations"),
            rrb.TimeSeriesView(origin=origin, contents=["+ $origin/*/action/**"], name="actions"),
            rrb.TimeSeriesView(origin=origin, contents=["+ $origin/*/reward"], name="rewards"),
        ),
        rrb.Spatial2DView(origin=f"{origin}/ep0/frame", name="episode 0"),
        name=name,
    )


def replay_frames(config: dict, reset_seed: int, obs: np.ndarray, act: np.ndarray) -> list[np.ndarray] | None:
    """The env's rgb_array frames of a logged episode (one per step, the state the action was
    chosen on), or None when the env has no renderer (or its dependency is missing) or the replayed
    observations leave the logged ones (a nondeterministic env).

    config: the run's config (the log's metadata `config`, as a dict); obs (T, obs_dim), act (T, act_dim)."""
    from pbrl.tasks.gym_task import make_env

    task = config["task"]
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            env = make_env(task["env_id"], task["observe"], task["max_steps"], render_mode="rgb_array")
    except Exception:  # no renderer, a missing extra (pygame), an env that is gone: traces only
        return None
    try:
        if "rgb_array" not in (env.metadata.get("render_modes") or []):
            return None
        discrete = hasattr(env.action_space, "n")
        o, _ = env.reset(seed=int(reset_seed))
        frames = []
        for t in range(obs.shape[0]):
            if not np.array_equal(o, obs[t]):
                return frames or None
            frame = env.render()
            if frame is None:
                return None
            stride = max(1, -(-frame.shape[0] // FRAME_HEIGHT))
            frames.append(np.ascontiguousarray(frame[::stride, ::stride]))
            a = int(np.argmax(act[t])) + int(getattr(env.action_space, "start", 0)) if discrete else act[t]
            o, _, terminated, truncated, _ = env.step(a)
            if terminated or truncated:
                break
        return frames
    except Exception:
        return None
    finally:
        env.close()


def send_frames(rec: rr.RecordingStream, entity: str, frames: list[np.ndarray], generation: int, episode: int) -> None:
    for t, frame in enumerate(frames):
        rec.set_time("step", sequence=t)
        rec.set_time("generation", sequence=generation)
        rec.set_time("episode", sequence=episode)
        rec.log(f"{entity}/frame", rr.Image(frame).compress(jpeg_quality=JPEG_QUALITY))
    rec.reset_time()
