"""Registers pbrl's config dataclasses with Hydra's ConfigStore (the schema of conf/), and the resolver
`${pbrl.path_part:KEY}`, which the run and sweep folders use for config strings: KEY's value, or a
ConfigError naming KEY when the value would leave the folder (a separator, `..`), before Hydra
creates any directory."""

from hydra.core.config_store import ConfigStore
from omegaconf import OmegaConf

from pbrl.config import RunConfig, check_path_part


def _path_part(key: str, *, _root_):
    return check_path_part(key, OmegaConf.select(_root_, key, throw_on_missing=True))


def register() -> None:
    ConfigStore.instance().store(name="run_config", node=RunConfig)
    for name, resolver in (("pbrl.path_part", _path_part),):
        if not OmegaConf.has_resolver(name):
            OmegaConf.register_new_resolver(name, resolver)
