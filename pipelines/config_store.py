"""Registers pbrl's config dataclasses with Hydra's ConfigStore (the schema of conf/)."""

from hydra.core.config_store import ConfigStore

from pbrl.config import RunConfig


def register() -> None:
    ConfigStore.instance().store(name="run_config", node=RunConfig)
