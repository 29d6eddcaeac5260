"""analysis.load reads logs of older schema versions: version 1 (before issue 9: /preference
without the feedback fields), version 2 (before issue 19: no /episode.final_observation, no
model_input metadata; their models read obs_action) and version 3 (before issue 24: no
/preference.grade, no /ranking)."""

from __future__ import annotations

import pandas as pd
from google.protobuf import descriptor_pb2, descriptor_pool, message_factory
from helpers import compose_run
from mcap_protobuf.writer import Writer

from analysis.report.command import main as report_main
from analysis.tables.load import load_run
from pbrl.log import schema
from pbrl.log.reader import LogScan, iter_log, seal
from pbrl.loop import run

OLD_TOPICS = ("/episode", "/preference", "/model", "/generation")  # /ranking came with version 4


def lacks(version: str) -> dict[str, set[str]]:
    """topic -> the fields a log of schema `version` lacks."""
    out = {topic: set(fields) for topic, fields in schema.missing_fields(version).items()}
    if int(version) < 3:
        out.setdefault("/episode", set()).add("final_observation")
    return out


def _old_classes(lacks: dict[str, set[str]]) -> dict[str, type]:
    """An older schema: today's field lists without the fields later versions added (numbers kept)."""
    F = descriptor_pb2.FieldDescriptorProto
    file = descriptor_pb2.FileDescriptorProto(name="pbrl_log_old.proto", package=schema.PACKAGE, syntax="proto3")
    for topic, (name, fields) in ((t, schema.TOPICS[t]) for t in OLD_TOPICS):
        msg = file.message_type.add(name=name)
        for number, (field, kind) in enumerate(fields, start=1):
            if field in lacks.get(topic, set()):
                continue
            label = F.LABEL_REPEATED if kind.endswith("[]") else F.LABEL_OPTIONAL
            msg.field.add(name=field, number=number, type=schema.PROTO_TYPES[kind], label=label)
    pool = descriptor_pool.DescriptorPool()
    pool.Add(file)
    return {
        t: message_factory.GetMessageClass(pool.FindMessageTypeByName(f"{schema.PACKAGE}.{schema.TOPICS[t][0]}"))
        for t in OLD_TOPICS
    }


def _rewrite(source, dest, version: str, drop_metadata: tuple[str, ...] = ()):
    """The same run written again with an older schema, as that version's pbrl wrote it."""
    dest.parent.mkdir()
    scan = LogScan(source)
    records = list(iter_log(source, scan=scan))
    classes, meta = _old_classes(lacks(version)), scan.metadata
    pbrl_meta = {k: v for k, v in meta["pbrl"].items() if k not in drop_metadata}
    with open(dest, "wb") as f:
        w = Writer(f)
        w.add_metadata("pbrl", seal("pbrl", {**pbrl_meta, "schema_version": version}))
        for topic, msg, t in records:
            cls = classes[topic]
            kept = {d.name for d in cls.DESCRIPTOR.fields}
            w.write_message(
                topic, cls(**{k.name: v for k, v in msg.ListFields() if k.name in kept}), log_time=t, publish_time=t
            )
        w.add_metadata("pbrl_end", seal("pbrl_end", meta["pbrl_end"]))
        w.finish()
    return classes


def test_version_1_log_reads_with_the_defaults(tmp_path):
    run(compose_run(["task=copy_memory", "budget.episodes=96", "seed=4"]), tmp_path / "new")
    new_log, v1 = tmp_path / "new" / "log.mcap", tmp_path / "v1" / "log.mcap"
    classes = _rewrite(new_log, v1, "1", drop_metadata=("model_input",))
    old, new = load_run(v1), load_run(new_log)
    assert old.metadata["schema_version"] == "1" and "oracle_label" not in {
        d.name for d in classes["/preference"].DESCRIPTOR.fields
    }
    p = old.tables["preferences"]
    assert (p["oracle_label"] == p["label"]).all() and (p["source"] == "synthetic").all() and (p["labeler"] == "").all()
    assert p["query_score"].isna().all() and p["response_s"].isna().all()
    for name in ("preferences", "episodes", "models", "generations"):  # the oracle's run: the same tables as today's
        pd.testing.assert_frame_equal(old.tables[name], new.tables[name])


def test_version_2_log_is_analysed_as_obs_action_without_final_observations(tmp_path, capsys):
    cfg = ["task=copy_memory", "budget.episodes=96", "seed=4", "model.input=obs_action"]
    run(compose_run(cfg), tmp_path / "new")
    v3, v2 = tmp_path / "new" / "log.mcap", tmp_path / "runs" / "v2" / "log.mcap"
    (tmp_path / "runs").mkdir()
    _rewrite(v3, v2, "2", drop_metadata=("model_input",))
    old, new = load_run(v2, arrays=True), load_run(v3, arrays=True)
    assert old.metadata["schema_version"] == "2" and "model_input" not in old.metadata
    assert old.model_input == "obs_action" == new.model_input
    assert old.tables["episodes"]["final_observation"].isna().all()
    assert (old.tables["preferences"]["grade"] == 0).all() and len(
        old.tables["preferences"]
    )  # no grades before version 4
    assert new.tables["episodes"]["final_observation"].map(len).eq(1).all()  # version 3: O_7 of every episode
    assert (
        new.tables["episodes"]["final_observation"].map(lambda o: float(o[0])) == 0.0
    ).all()  # Copy Memory's O_7 = 0
    for name in ("preferences", "models", "generations"):
        pd.testing.assert_frame_equal(old.tables[name], new.tables[name])
    scalars = [
        c for c in new.tables["episodes"] if c not in ("observations", "actions", "rewards", "final_observation")
    ]
    pd.testing.assert_frame_equal(old.tables["episodes"][scalars], new.tables["episodes"][scalars])
    assert report_main([str(tmp_path / "runs"), "-o", str(tmp_path / "report")]) == 0
    assert "v2" in (tmp_path / "report" / "report.md").read_text()


def test_version_3_log_reads_with_grade_zero(tmp_path):
    run(compose_run(["task=copy_memory", "budget.episodes=96", "seed=4"]), tmp_path / "new")
    new_log, v3 = tmp_path / "new" / "log.mcap", tmp_path / "v3" / "log.mcap"
    classes = _rewrite(new_log, v3, "3")
    assert "grade" not in {d.name for d in classes["/preference"].DESCRIPTOR.fields}
    assert "final_observation" in {d.name for d in classes["/episode"].DESCRIPTOR.fields}
    old, new = load_run(v3, arrays=True), load_run(new_log, arrays=True)
    assert (old.tables["preferences"]["grade"] == 0).all() and len(old.tables["preferences"])
    for name in ("preferences", "models", "generations"):
        pd.testing.assert_frame_equal(old.tables[name], new.tables[name])
    e_old, e_new = old.tables["episodes"], new.tables["episodes"]
    assert all((a == b).all() for a, b in zip(e_old["final_observation"], e_new["final_observation"]))
