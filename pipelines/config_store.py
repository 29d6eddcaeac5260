"""Registers pbrl's config dataclasses with Hydra's ConfigStore (the schema of conf/), and two resolvers:
- `${pbrl.path_part:KEY}`, which the run and sweep folders use for config strings: KEY's value, or a
  ConfigError naming KEY when the value would leave the folder (a separator, `..`), or naming
  task.env_id when task=gym has none (`require_env_id`), before Hydra creates any directory;
- `${pbrl.ray_object_store:ADDRESS}` (conf/hydra/launcher/pbrl_ray.yaml): hydra-ray-launcher's own
  object store size for a private Ray instance (address local or null), none for a running cluster, which
  Ray refuses a size for."""

from hydra.core.config_store import ConfigStore
from omegaconf import OmegaConf

from pbrl.config import ConfigError, RunConfig, check_path_part

GYM_NAME = "${task.env_id}"  # conf/task/gym.yaml names the task after its env


def require_env_id(cfg) -> None:
    """ConfigError naming task.env_id when task=gym is composed without one. (conf/task/gym.yaml cannot
    mark it `???`: Hydra merges that onto the schema's default "" and keeps the default.)"""
    task = cfg.get("task")
    if task is None or task.get("env_id") != "" or not OmegaConf.is_interpolation(task, "name"):
        return
    if OmegaConf.to_container(task, resolve=False)["name"] == GYM_NAME:
        raise ConfigError(
            "invalid config: task.env_id is required for task=gym (task.env_id=ID, any registered gymnasium id)"
        )


def _path_part(key: str, *, _root_):
    if key == "task.name":
        require_env_id(_root_)
    return check_path_part(key, OmegaConf.select(_root_, key, throw_on_missing=True))


RAY_LOCAL_OBJECT_STORE = 78_643_200  # hydra-ray-launcher 1.2.2's default (hydra_plugins/hydra_ray_launcher/_core.py)


def _ray_object_store(address):
    return RAY_LOCAL_OBJECT_STORE if address in (None, "local") else None


def register() -> None:
    ConfigStore.instance().store(name="run_config", node=RunConfig)
    for name, resolver in (("pbrl.path_part", _path_part), ("pbrl.ray_object_store", _ray_object_store)):
        if not OmegaConf.has_resolver(name):
            OmegaConf.register_new_resolver(name, resolver)
