"""analysis.load reads older logs: schema version 1 (before issue 9: /preference without the feedback
fields) and 2 (before issue 24: without /preference.grade and /ranking)."""

from __future__ import annotations

import pandas as pd
from google.protobuf import descriptor_pb2, descriptor_pool, message_factory
from mcap_protobuf.writer import Writer

from analysis.load import load_run
from helpers import compose_run
from pbrl.log import schema
from pbrl.log.reader import LogScan, iter_log, seal
from pbrl.train import run


OLD_TOPICS = ("/episode", "/preference", "/model", "/generation")  # /ranking came with version 4


def _old_classes(version: str) -> dict[str, type]:
    """An older schema: today's field lists without what later versions added."""
    F = descriptor_pb2.FieldDescriptorProto
    missing = schema.missing_fields(version)
    file = descriptor_pb2.FileDescriptorProto(name=f"pbrl_log_v{version}.proto", package=schema.PACKAGE, syntax="proto3")
    for topic, (name, fields) in ((t, schema.TOPICS[t]) for t in OLD_TOPICS):
        msg = file.message_type.add(name=name)
        for number, (field, kind) in enumerate(fields, start=1):
            if field in missing.get(topic, {}):
                continue
            label = F.LABEL_REPEATED if kind.endswith("[]") else F.LABEL_OPTIONAL
            msg.field.add(name=field, number=number, type=schema._TYPES[kind], label=label)
    pool = descriptor_pool.DescriptorPool()
    pool.Add(file)
    return {t: message_factory.GetMessageClass(pool.FindMessageTypeByName(f"{schema.PACKAGE}.{schema.TOPICS[t][0]}")) for t in OLD_TOPICS}


def _rewritten(tmp_path, version: str):
    """A run's log, and the same run written with an older schema version."""
    run(compose_run(["task=copy_memory", "budget.episodes=96", "seed=4"]), tmp_path / "new")
    v2 = tmp_path / "new" / "log.mcap"
    v1 = tmp_path / f"v{version}" / "log.mcap"
    v1.parent.mkdir()
    scan = LogScan(v2)
    records = list(iter_log(v2, scan=scan))
    classes, meta = _old_classes(version), scan.metadata
    with open(v1, "wb") as f:
        w = Writer(f)
        w.add_metadata("pbrl", seal("pbrl", {**meta["pbrl"], "schema_version": version}))
        for topic, msg, t in records:
            cls = classes[topic]
            kept = {d.name for d in cls.DESCRIPTOR.fields}
            w.write_message(topic, cls(**{k.name: v for k, v in msg.ListFields() if k.name in kept}), log_time=t, publish_time=t)
        w.add_metadata("pbrl_end", seal("pbrl_end", meta["pbrl_end"]))
        w.finish()
    return load_run(v1), load_run(v2), classes


def test_version_1_log_reads_with_the_defaults(tmp_path):
    old, new, classes = _rewritten(tmp_path, "1")
    assert old.metadata["schema_version"] == "1" and "oracle_label" not in {d.name for d in classes["/preference"].DESCRIPTOR.fields}
    p = old.tables["preferences"]
    assert (p["oracle_label"] == p["label"]).all() and (p["source"] == "synthetic").all() and (p["labeler"] == "").all()
    assert p["query_score"].isna().all() and p["response_s"].isna().all()
    for name in ("preferences", "episodes", "models", "generations"):  # the oracle's run: the same tables as version 2's
        pd.testing.assert_frame_equal(old.tables[name], new.tables[name])


def test_version_2_log_reads_with_grade_zero(tmp_path):
    old, new, classes = _rewritten(tmp_path, "2")
    assert "grade" not in {d.name for d in classes["/preference"].DESCRIPTOR.fields} and "oracle_label" in {d.name for d in classes["/preference"].DESCRIPTOR.fields}
    assert (old.tables["preferences"]["grade"] == 0).all() and len(old.tables["preferences"])
    for name in ("preferences", "episodes", "models", "generations"):
        pd.testing.assert_frame_equal(old.tables[name], new.tables[name])
