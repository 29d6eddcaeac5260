"""Any registered gymnasium env as a pbrl task (`task=gym`, `task.env_id`): inspect it, wrap it,
vectorise it with gymnasium's own vector envs.

The agent and the model see, per step, the env's observation flattened to a float32 vector
(a Discrete observation one-hot), restricted to the indices `task.observe` (null: all of them).
Action spaces: Box (the policy's outputs, clipped to the box) and Discrete (one logit per
action, argmax; the log and the model get the action one-hot). Episodes end when the env
terminates or truncates: at `task.max_steps` (a TimeLimit), else at the env's registered time
limit, else at a POPGym env's own `max_episode_length`.

`inspect(task)` checks all of that on one env before any compute and raises ConfigError with
one line naming the key and what to install or set; `make_vec(task, n)` builds the vector env.
"""

from __future__ import annotations

import difflib
import functools
import importlib
import warnings

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from pbrl.config import ConfigError, TaskConfig
from pbrl.config.builtin_tasks import TaskEnv

# Env ids that need an optional dependency: prefix -> (module to import, what to install).
EXTRAS = {
    "popgym-": ("popgym", "pip install -e '.[popgym]'"),
}
BOX2D_HINT = "pip install -e '.[box2d]'"


class Observe(gym.ObservationWrapper):
    """The env's observation as a float32 vector: flattened (Discrete: one-hot), then the
    `indices` only (None: all)."""

    def __init__(self, env: gym.Env, indices: list[int] | None):
        super().__init__(env)
        space = env.observation_space
        self._discrete = isinstance(space, spaces.Discrete)
        full = int(space.n) if self._discrete else int(np.prod(space.shape))
        self._start = int(space.start) if self._discrete else 0
        self._indices = np.arange(full) if indices is None else np.asarray(indices, dtype=np.int64)
        if self._discrete:
            low, high = np.zeros(full, np.float32), np.ones(full, np.float32)
        else:
            low = np.broadcast_to(space.low, space.shape).reshape(-1).astype(np.float32)
            high = np.broadcast_to(space.high, space.shape).reshape(-1).astype(np.float32)
        self.observation_space = spaces.Box(low[self._indices], high[self._indices], dtype=np.float32)
        self._full = full

    def observation(self, observation) -> np.ndarray:
        if self._discrete:
            x = np.zeros(self._full, dtype=np.float32)
            x[int(observation) - self._start] = 1.0
        else:
            x = np.asarray(observation, dtype=np.float32).reshape(-1)
        return x[self._indices]


def _import_extra(env_id: str) -> None:
    for prefix, (module, install) in EXTRAS.items():
        if env_id.startswith(prefix):
            try:
                importlib.import_module(module)  # registers its envs with gymnasium
            except ImportError as err:
                raise ConfigError(
                    f"invalid config: task.env_id={env_id!r} needs the {module} package ({err}); install it: {install}"
                ) from None


def _time_limit(env: gym.Env, max_steps: int | None) -> int | None:
    if max_steps is not None:
        return max_steps
    if env.spec is not None and env.spec.max_episode_steps is not None:
        return int(env.spec.max_episode_steps)
    length = getattr(env.unwrapped, "max_episode_length", None)  # POPGym's own episode length
    return int(length) if length is not None else None


def make_env(env_id: str, observe: list[int] | None, max_steps: int | None, render_mode: str | None = None) -> gym.Env:
    """One wrapped env (module level, so AsyncVectorEnv can pickle `functools.partial`s of it)."""
    _import_extra(env_id)
    kwargs = {"disable_env_checker": True}  # inspect() has checked the spaces; the checker costs per step
    if max_steps is not None:
        kwargs["max_episode_steps"] = max_steps
    if render_mode is not None:
        kwargs["render_mode"] = render_mode
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # gymnasium's notes on old env versions and passive checks
        env = gym.make(env_id, **kwargs)
    return Observe(env, observe)


def inspect(task: TaskConfig) -> TaskEnv:
    """What the loop needs to know about task.env_id: one env is made, checked and closed.

    Raises ConfigError (one line: the key, the value, and what to install or set) for an unknown
    id, a missing optional dependency, an unsupported observation or action space, observe
    indices out of range, or an env without a time limit and no task.max_steps."""
    env_id = task.env_id
    _import_extra(env_id)
    try:
        gym.spec(env_id)
    except (gym.error.Error, ModuleNotFoundError) as err:
        close = difflib.get_close_matches(env_id, list(gym.registry), n=3)
        hint = f"; did you mean {', '.join(close)}?" if close else ""
        raise ConfigError(
            f"invalid config: task.env_id={env_id!r} is not a registered gymnasium environment ({err}){hint}"
        ) from None
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            raw = gym.make(env_id, **({} if task.max_steps is None else {"max_episode_steps": task.max_steps}))
    except gym.error.DependencyNotInstalled as err:
        hint = f" (or {BOX2D_HINT})" if "box2d" in str(err).lower() else ""
        raise ConfigError(f"invalid config: task.env_id={env_id!r} needs a missing dependency: {err}{hint}") from None
    try:
        obs_space, act_space = raw.observation_space, raw.action_space
        if isinstance(obs_space, spaces.Discrete):
            full = int(obs_space.n)
        elif isinstance(obs_space, spaces.Box):
            full = int(np.prod(obs_space.shape))
        else:
            raise ConfigError(
                f"invalid config: task.env_id={env_id!r} has observation space {obs_space}; allowed: Box, Discrete"
            )
        if isinstance(act_space, spaces.Discrete):
            act_dim, discrete = int(act_space.n), True
        elif isinstance(act_space, spaces.Box) and len(act_space.shape) == 1:
            act_dim, discrete = int(act_space.shape[0]), False
        else:
            raise ConfigError(
                f"invalid config: task.env_id={env_id!r} has action space {act_space}; allowed: Box (1-D), Discrete"
            )
        bad = [i for i in (task.observe or []) if i >= full]
        if bad:
            raise ConfigError(
                f"invalid config: task.observe={task.observe!r}; allowed: indices in [0, {full}) of {env_id}'s observation ({full} values)"
            )
        steps = _time_limit(raw, task.max_steps)
        if steps is None:
            raise ConfigError(f"invalid config: task.max_steps=None; {env_id!r} has no time limit: set task.max_steps")
    finally:
        raw.close()
    obs_dim = full if task.observe is None else len(task.observe)
    return TaskEnv(
        env_id, steps=steps, obs_dim=obs_dim, act_dim=act_dim, title=task.name, discrete=discrete, native=False
    )


def make_vec(task: TaskConfig, num_envs: int) -> gym.vector.VectorEnv:
    """num_envs wrapped envs in gymnasium's SyncVectorEnv (task.vector = sync) or AsyncVectorEnv
    (async: one worker process per sub-env). Autoreset is gymnasium's default (next step); the
    rollout discards what a sub-env does after its episode ended."""
    fn = functools.partial(make_env, task.env_id, None if task.observe is None else list(task.observe), task.max_steps)
    fns = [fn] * num_envs
    if task.vector == "async":
        return gym.vector.AsyncVectorEnv(fns, context="spawn")
    return gym.vector.SyncVectorEnv(fns)
