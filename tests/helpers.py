"""Test helpers: compose the real Hydra configs; read a log's messages as plain dicts."""

from __future__ import annotations

from pathlib import Path

from google.protobuf.json_format import MessageToDict
from hydra import compose, initialize_config_dir

from pbrl.config import RunConfig
from pbrl.log.reader import LogScan, iter_log
from pipelines.config_store import register
from pipelines.train import to_run_config

CONF = Path(__file__).resolve().parents[1] / "conf"


def compose_run(overrides: list[str] | None = None) -> RunConfig:
    """The RunConfig that `python -m pipelines.train <overrides>` would run (progress bar off)."""
    register()
    with initialize_config_dir(version_base="1.3", config_dir=str(CONF)):
        cfg = compose(config_name="train", overrides=["log.progress=false", *(overrides or [])])
    return to_run_config(cfg)


def messages(path) -> tuple[LogScan, dict[str, list[dict]]]:
    """Every message of a log, decoded from the file's own schemas, grouped by topic.

    Fields at their default (0, "") are kept, so dicts compare field by field.
    """
    scan = LogScan(Path(path))
    out: dict[str, list[dict]] = {}
    for topic, msg, _ in iter_log(path, scan=scan):
        d = MessageToDict(msg, preserving_proto_field_name=True, always_print_fields_with_no_presence=True, unquote_int64_if_possible=True)
        out.setdefault(topic, []).append(d)
    return scan, out
