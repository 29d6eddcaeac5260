"""analysis.load: finding logs, one row per record with identity columns, arrays on request,
truncated logs recovered with one warning, bad files named and skipped."""

from __future__ import annotations

import json
import math
import shutil
import warnings

import numpy as np
import pandas as pd
import pytest
from google.protobuf import descriptor_pb2, descriptor_pool, message_factory
from helpers import messages
from mcap.reader import make_reader
from mcap.writer import Writer as McapWriter
from mcap_protobuf.writer import Writer as ProtobufWriter

from analysis.tables.dataset import load_dir
from analysis.tables.load import IDENTITY, TABLES, TruncatedLogWarning, find_logs, load_run, scalar_fields
from pbrl.log.reader import LogError, read_metadata


def _log(runs_dir, task, condition, seed):
    return runs_dir / task / condition / f"seed{seed}" / "log.mcap"


def test_find_logs_recursive_and_single_file(runs_dir, run_specs, tmp_path):
    logs = find_logs(runs_dir)
    assert len(logs) == len(run_specs)
    assert logs == sorted(logs)
    one = _log(runs_dir, "copy_memory", "no_memory", 1)
    assert find_logs(one) == [one]
    (tmp_path / "other.mcap").write_bytes(b"x")  # only files named log.mcap are runs
    assert find_logs(tmp_path) == []
    with pytest.raises(FileNotFoundError, match="nope"):
        find_logs(tmp_path / "nope")


@pytest.mark.slow
def test_tables_hold_every_record_with_its_run_identity(runs_dir, run_specs):
    ds = load_dir(runs_dir, progress=False)
    assert not ds.bad and not ds.truncated and len(ds.runs) == len(run_specs)
    for task, condition, seed, _ in run_specs:
        scan, msgs = messages(_log(runs_dir, task, condition, seed))
        run = f"{task}/{condition}/seed{seed}"
        meta = read_metadata(_log(runs_dir, task, condition, seed))
        for name, topic in TABLES.items():
            table = ds.tables[name]
            rows = table[table["run"] == run]
            assert len(rows) == scan.counts.get(topic, 0)
            assert list(table.columns[: len(IDENTITY)]) == list(IDENTITY)
            if len(rows):
                assert set(rows["task"]) == {task} and set(rows["condition"]) == {condition}
                assert set(rows["seed"]) == {seed} and set(rows["history"]) == {int(meta["history"])}
                kernel = rows["kernel_size"].iloc[0]
                assert (pd.isna(kernel) and meta["kernel_size"] == "") or kernel == int(meta["kernel_size"])
            # field by field against the protobuf messages, every scalar field, every record
            expected = pd.DataFrame(msgs.get(topic, []), columns=scalar_fields(topic))
            got = rows[scalar_fields(topic)].reset_index(drop=True)
            for col in scalar_fields(topic):
                a, b = got[col].to_numpy(), expected[col].to_numpy()
                if got[col].dtype.kind == "f":
                    b = b.astype(np.float64)
                    assert np.array_equal(a, b, equal_nan=True), (run, topic, col)
                else:
                    assert [str(x) for x in a] == [str(x) for x in b], (run, topic, col)
    assert ds.identity.set_index("run").loc["copy_memory/no_memory/seed1", "history"] == 1
    assert pd.isna(ds.identity.set_index("run").loc["copy_memory/true_return/seed1", "kernel_size"])


@pytest.mark.slow
def test_arrays_only_on_request_and_only_where_wanted(runs_dir):
    path = _log(runs_dir, "pendulum_xy", "return_model", 1)
    plain = load_run(path)
    assert not set(["observations", "actions", "rewards"]) & set(plain.tables["episodes"].columns)
    run = load_run(path, arrays=True, want_arrays=lambda g, role: role == "eval" and g == 2)
    eps = run.tables["episodes"]
    wanted = (eps["role"] == "eval") & (eps["generation"] == 2)
    assert wanted.sum() == 8
    assert eps.loc[~wanted, "observations"].isna().all()
    for row in eps[wanted].itertuples():
        assert row.observations.shape == (row.steps, row.obs_dim) == (200, 2)
        assert row.actions.shape == (200, 1) and row.rewards.shape == (200,)
        assert math.isclose(row.rewards.astype(np.float64).sum(), row.true_return, rel_tol=1e-9)
        # [cos θ, sin θ] lies on the unit circle
        assert np.allclose(np.hypot(row.observations[:, 0], row.observations[:, 1]), 1.0, atol=1e-5)
    _, msgs = messages(path)
    first = next(m for m in msgs["/episode"] if m["generation"] == 2 and m["role"] == "eval")
    got = eps[wanted].sort_values("episode").iloc[0]
    assert np.array_equal(got["observations"].ravel(), np.float32(first["observations"]))


def _cut_mid_chunk(src, dst, chunk_number):
    """Copy src to dst cut in the middle of its chunk_number-th chunk; returns dst."""
    data = src.read_bytes()
    with open(src, "rb") as f:
        chunks = make_reader(f).get_summary().chunk_indexes
    c = chunks[chunk_number]
    dst.parent.mkdir(parents=True, exist_ok=True)
    dst.write_bytes(data[: c.chunk_start_offset + c.chunk_length // 2])
    return dst


def test_truncated_log_is_read_to_its_last_complete_chunk_with_one_warning(runs_dir, tmp_path):
    src = _log(runs_dir, "copy_memory", "return_model", 1)
    full = load_run(src)
    cut = _cut_mid_chunk(src, tmp_path / "killed" / "log.mcap", 5)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        run = load_run(cut)
    mine = [w for w in caught if issubclass(w.category, TruncatedLogWarning)]
    assert len(mine) == 1
    assert str(cut) in str(mine[0].message) and f"recovered {run.records} records" in str(mine[0].message)
    assert run.status == "truncated" and not run.complete and run.end == {}
    n_gen = len(run.tables["generations"])
    assert 0 < n_gen < len(full.tables["generations"])
    for name in TABLES:  # a prefix of the whole log: complete generations only
        part, whole = run.tables[name], full.tables[name]
        pd.testing.assert_frame_equal(part, whole.iloc[: len(part)].reset_index(drop=True))
        if len(part):
            assert part["generation"].max() == n_gen - 1
    assert len(run.tables["episodes"]) == 40 * n_gen  # 32 training + 8 eval per generation


def _foreign_protobuf_log(path, metadata, fields=("episode",)):
    """An MCAP file with pbrl metadata whose /episode schema has only `fields`."""
    F = descriptor_pb2.FieldDescriptorProto
    file = descriptor_pb2.FileDescriptorProto(name="old.proto", package="pbrl.log", syntax="proto3")
    msg = file.message_type.add(name="Episode")
    for i, name in enumerate(fields, 1):
        msg.field.add(name=name, number=i, type=F.TYPE_UINT64, label=F.LABEL_OPTIONAL)
    pool = descriptor_pool.DescriptorPool()
    pool.Add(file)
    cls = message_factory.GetMessageClass(pool.FindMessageTypeByName("pbrl.log.Episode"))
    with open(path, "wb") as f:
        w = ProtobufWriter(f)
        w.add_metadata("pbrl", metadata)
        w.write_message("/episode", cls(episode=1), log_time=0, publish_time=0)
        w.finish()


def test_bad_logs_are_named_and_the_rest_analysed(runs_dir, tmp_path):
    root = tmp_path / "runs"
    good = [("copy_memory", "return_model", 1), ("copy_memory", "true_return", 1)]
    for task, condition, seed in good:
        dst = root / task / condition / f"seed{seed}"
        dst.mkdir(parents=True)
        shutil.copy(_log(runs_dir, task, condition, seed), dst / "log.mcap")
    bad = {
        name: root / "bad" / name / "log.mcap"
        for name in ("empty", "foreign", "nometa", "version", "fields", "corrupt")
    }
    for p in bad.values():
        p.parent.mkdir(parents=True)
    bad["empty"].write_bytes(b"")
    bad["foreign"].write_text("time,value\n0,1\n")
    with open(bad["nometa"], "wb") as f:  # a valid MCAP file, but not a pbrl log
        w = McapWriter(f)
        w.start()
        w.add_metadata("other", {"a": "b"})
        w.finish()
    meta = read_metadata(_log(runs_dir, "copy_memory", "return_model", 1))
    _foreign_protobuf_log(bad["version"], {**meta, "schema_version": "0"})
    _foreign_protobuf_log(bad["fields"], meta)  # right version, but /episode lacks fields
    data = bytearray(_log(runs_dir, "copy_memory", "reward_model", 1).read_bytes())
    data[len(data) // 3 : len(data) // 3 + 64] = bytes(64)  # zeroed bytes inside a compressed chunk
    bad["corrupt"].write_bytes(bytes(data))
    _cut_mid_chunk(_log(runs_dir, "copy_memory", "no_memory", 1), root / "bad" / "killed" / "log.mcap", 3)

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        ds = load_dir(root, progress=False)
    # A chunk that fails its CRC: the run is read up to it and marked damaged (issue 11), not complete.
    assert {r.run for r in ds.runs} == {
        "copy_memory/return_model/seed1",
        "copy_memory/true_return/seed1",
        "bad/killed",
        "bad/corrupt",
    }
    assert sorted(r.run for r in ds.truncated) == ["bad/corrupt", "bad/killed"]
    corrupt = next(r for r in ds.runs if r.run == "bad/corrupt")
    assert corrupt.status == "damaged" and not corrupt.complete and "chunk at byte" in corrupt.damage
    assert sum(issubclass(w.category, TruncatedLogWarning) for w in caught) == 2
    reasons = {b.path: b.reason for b in ds.bad}
    assert set(reasons) == set(bad.values()) - {bad["corrupt"]}
    bad.pop("corrupt")
    for name, path in bad.items():
        assert str(path) in reasons[path]  # every error names its file
    assert "empty" in reasons[bad["empty"]]
    assert "not an MCAP" in reasons[bad["foreign"]]
    assert "no pbrl metadata" in reasons[bad["nometa"]]
    assert "schema" in reasons[bad["version"]] and "schema mismatch" in reasons[bad["fields"]]
    assert set(ds.episodes["run"]) == {r.run for r in ds.runs}


def test_single_bad_file_raises_naming_it(tmp_path):
    p = tmp_path / "log.mcap"
    p.write_bytes(b"\x89MCAP0\r\n" + b"\x00" * 10)
    with pytest.raises(LogError, match=str(p)):
        load_run(p)
    p.write_text(json.dumps({"not": "mcap"}))
    with pytest.raises(LogError, match="not an MCAP"):
        load_run(p)


@pytest.mark.slow
def test_load_dir_in_worker_processes_equals_in_process(runs_dir):
    one, two = load_dir(runs_dir, progress=False, jobs=1), load_dir(runs_dir, progress=False, jobs=2)
    assert [r.run for r in one.runs] == [r.run for r in two.runs] and len(one.runs) > 1
    for name in one.tables:
        pd.testing.assert_frame_equal(one.tables[name], two.tables[name])
