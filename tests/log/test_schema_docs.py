"""The README documents every topic and field of the log, and every metadata key."""

from pathlib import Path

from pbrl.log.schema import TOPICS
from pbrl.tasks import task_env
from pbrl.train import _metadata
from helpers import compose_run
from pbrl.policy import PolicySpec
from pbrl.return_model import TrueReturn

README = (Path(__file__).resolve().parents[2] / "README.md").read_text()


def test_every_topic_and_field_is_in_the_readme():
    for topic, (_, fields) in TOPICS.items():
        assert f"`{topic}`" in README
        for field, _ in fields:
            assert f"`{field}`" in README, f"{topic}.{field} is not documented"


def test_every_metadata_key_is_in_the_readme():
    cfg = compose_run(["condition=true_return"])
    meta = _metadata(cfg, PolicySpec(1, 1, 4, (16, 16)), TrueReturn(), task_env(cfg.task))
    for key in meta:
        assert f"`{key}`" in README, key
