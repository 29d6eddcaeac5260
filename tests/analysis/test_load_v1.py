"""analysis.load reads schema-version-1 logs (before issue 9: /preference without the feedback fields)."""

from __future__ import annotations

import pandas as pd
from google.protobuf import descriptor_pb2, descriptor_pool, message_factory
from mcap_protobuf.writer import Writer

from analysis.load import load_run
from helpers import compose_run
from pbrl.log import schema
from pbrl.log.reader import LogScan, iter_log, seal
from pbrl.train import run


def _v1_classes() -> dict[str, type]:
    """The version-1 schema: today's field lists without what version 2 added."""
    F = descriptor_pb2.FieldDescriptorProto
    file = descriptor_pb2.FileDescriptorProto(name="pbrl_log_v1.proto", package=schema.PACKAGE, syntax="proto3")
    for topic, (name, fields) in schema.TOPICS.items():
        msg = file.message_type.add(name=name)
        for number, (field, kind) in enumerate(fields, start=1):
            if field in schema.V1_DEFAULTS.get(topic, {}):
                continue
            label = F.LABEL_REPEATED if kind.endswith("[]") else F.LABEL_OPTIONAL
            msg.field.add(name=field, number=number, type=schema._TYPES[kind], label=label)
    pool = descriptor_pool.DescriptorPool()
    pool.Add(file)
    return {t: message_factory.GetMessageClass(pool.FindMessageTypeByName(f"{schema.PACKAGE}.{n}")) for t, (n, _) in schema.TOPICS.items()}


def test_version_1_log_reads_with_the_defaults(tmp_path):
    run(compose_run(["task=copy_memory", "budget.episodes=96", "seed=4"]), tmp_path / "v2")
    v2 = tmp_path / "v2" / "log.mcap"
    v1 = tmp_path / "v1" / "log.mcap"
    v1.parent.mkdir()
    scan = LogScan(v2)
    records = list(iter_log(v2, scan=scan))
    classes, meta = _v1_classes(), scan.metadata
    with open(v1, "wb") as f:  # the same run, written with the version-1 schema
        w = Writer(f)
        w.add_metadata("pbrl", seal("pbrl", {**meta["pbrl"], "schema_version": "1"}))
        for topic, msg, t in records:
            cls = classes[topic]
            kept = {d.name for d in cls.DESCRIPTOR.fields}
            w.write_message(topic, cls(**{k.name: v for k, v in msg.ListFields() if k.name in kept}), log_time=t, publish_time=t)
        w.add_metadata("pbrl_end", seal("pbrl_end", meta["pbrl_end"]))
        w.finish()
    old, new = load_run(v1), load_run(v2)
    assert old.metadata["schema_version"] == "1" and "oracle_label" not in {d.name for d in classes["/preference"].DESCRIPTOR.fields}
    p = old.tables["preferences"]
    assert (p["oracle_label"] == p["label"]).all() and (p["source"] == "synthetic").all() and (p["labeler"] == "").all()
    assert p["query_score"].isna().all() and p["response_s"].isna().all()
    for name in ("preferences", "episodes", "models", "generations"):  # the oracle's run: the same tables as version 2's
        pd.testing.assert_frame_equal(old.tables[name], new.tables[name])
