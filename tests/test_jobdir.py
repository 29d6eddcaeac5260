"""The job directory's state machine (pbrl/job/directory.py): every state a killed run can leave resolves
to a resume from a log that holds the checkpoint's generations, or to a fresh start that keeps
every old file under a name saying what it is."""

from __future__ import annotations

import json

import numpy as np
import pytest
from helpers import write_tiny_log

from pbrl.config.diff import comparable_config
from pbrl.job import checkpoint
from pbrl.job import directory as jobdir
from pbrl.log.reader import scan_log

CONFIG = {"seed": 1, "task": {"name": "copy_memory"}, "log": {"progress": False}, "checkpoint": {"every": 1}}
OTHER = {**CONFIG, "seed": 2}


def _log(path, generations: int, config=CONFIG, close: str | None = None):
    write_tiny_log(path, generations, close, episodes=2, metadata={"config": json.dumps(config)})
    return path


def _checkpoint(d, generation: int, config=CONFIG):
    payload = {
        "format": checkpoint.FORMAT,
        "config": comparable_config(config),
        "state": {"generation": generation},
    }
    checkpoint.write_atomic(d / checkpoint.NAME, payload)


def _files(d) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(d.iterdir())}


def test_empty_directory_is_a_fresh_run(tmp_path):
    job = jobdir.prepare(tmp_path, CONFIG)
    assert job.write_path == tmp_path / "log.mcap" and job.payload is None and job.previous_logs == []


def test_checkpoint_resumes_from_the_log(tmp_path):
    _log(tmp_path / "log.mcap", 3)
    _checkpoint(tmp_path, 2)
    job = jobdir.prepare(tmp_path, CONFIG)
    assert job.write_path == tmp_path / "log.resume.mcap" and job.resume_from == tmp_path / "log.mcap"
    assert job.start_generation == 2 and job.previous_logs == [tmp_path / "log.mcap"]


def test_resume_killed_during_its_copy_is_removed_and_the_source_kept(tmp_path):
    _log(tmp_path / "log.mcap", 3)
    _checkpoint(tmp_path, 3)
    _log(tmp_path / "log.resume.mcap", 1)  # the copy got one generation far
    job = jobdir.prepare(tmp_path, CONFIG)
    assert job.resume_from == tmp_path / "log.mcap" and not (tmp_path / "log.resume.mcap").exists()


def test_resume_killed_after_its_checkpoint_becomes_the_source(tmp_path):
    _log(tmp_path / "log.mcap", 3)
    _log(tmp_path / "log.resume.prev.mcap", 2)  # an older source, superseded
    _log(tmp_path / "log.resume.mcap", 5)
    _checkpoint(tmp_path, 4)
    job = jobdir.prepare(tmp_path, CONFIG)
    prev = tmp_path / "log.resume.prev.mcap"
    assert job.resume_from == prev and scan_log(prev).counts["/generation"] == 5
    assert not (tmp_path / "log.resume.mcap").exists()
    assert job.previous_logs == [prev, tmp_path / "log.mcap"]


def test_no_log_holds_the_checkpoint_starts_afresh_keeping_everything(tmp_path):
    _log(tmp_path / "log.mcap", 3)
    _checkpoint(tmp_path, 5)
    before = _files(tmp_path)
    job = jobdir.prepare(tmp_path, CONFIG)
    assert job.payload is None and job.write_path == tmp_path / "log.mcap"
    after = _files(tmp_path)
    assert after == {"log.incomplete-1.mcap": before["log.mcap"], "checkpoint.orphan-1.pt": before["checkpoint.pt"]}
    assert job.previous_logs == [tmp_path / "log.incomplete-1.mcap"] and job.notes


def test_complete_log_with_leftovers_of_a_killed_commit(tmp_path):
    _log(tmp_path / "log.mcap", 3, close="complete")
    _checkpoint(tmp_path, 2)
    _log(tmp_path / "log.resume.prev.mcap", 2)
    (tmp_path / "checkpoint.pt.tmp").write_bytes(b"half")
    log = (tmp_path / "log.mcap").read_bytes()
    with pytest.raises(jobdir.AlreadyComplete):
        jobdir.prepare(tmp_path, CONFIG)
    assert _files(tmp_path) == {"log.mcap": log}


def test_complete_log_of_another_config_is_an_error_touching_nothing(tmp_path):
    _log(tmp_path / "log.mcap", 3, config=OTHER, close="complete")
    _checkpoint(tmp_path, 2)
    before = _files(tmp_path)
    with pytest.raises(checkpoint.CheckpointError, match="seed"):
        jobdir.prepare(tmp_path, CONFIG)
    assert _files(tmp_path) == before


def test_without_checkpoint_every_log_is_moved_aside(tmp_path):
    _log(tmp_path / "log.mcap", 3, close="interrupted")
    _log(tmp_path / "log.resume.mcap", 1)
    job = jobdir.prepare(tmp_path, CONFIG)
    assert job.payload is None and sorted(_files(tmp_path)) == ["log.incomplete-1.mcap", "log.incomplete-2.mcap"]


def test_damaged_log_is_moved_aside_as_damaged(tmp_path):
    _log(tmp_path / "log.mcap", 3, close="complete")
    data = bytearray((tmp_path / "log.mcap").read_bytes())
    data[len(data) // 2] ^= 0x10
    (tmp_path / "log.mcap").write_bytes(bytes(data))
    jobdir.prepare(tmp_path, CONFIG)
    assert list(_files(tmp_path)) == ["log.damaged-1.mcap"]


def test_unfinished_checkpoint_write_is_removed(tmp_path):
    _log(tmp_path / "log.mcap", 3)
    _checkpoint(tmp_path, 2)
    (tmp_path / "checkpoint.pt.tmp").write_bytes(b"pbrl-checkpoint-2 abc")
    job = jobdir.prepare(tmp_path, CONFIG)
    assert job.start_generation == 2 and not (tmp_path / "checkpoint.pt.tmp").exists()


@pytest.mark.parametrize("bad", [{"seed": 2}, {"task": {"name": "pendulum_xy"}}])
def test_foreign_checkpoint_is_an_error_touching_nothing(tmp_path, bad):
    _log(tmp_path / "log.mcap", 3)
    _checkpoint(tmp_path, 2, config={**CONFIG, **bad})
    before = _files(tmp_path)
    with pytest.raises(checkpoint.CheckpointError, match=r"checkpoint.pt: foreign checkpoint"):
        jobdir.prepare(tmp_path, CONFIG)
    assert _files(tmp_path) == before


def test_every_flipped_byte_of_a_checkpoint_is_an_error_naming_it(tmp_path):
    _log(tmp_path / "log.mcap", 3)
    _checkpoint(tmp_path, 2)
    good = (tmp_path / "checkpoint.pt").read_bytes()
    positions = np.random.default_rng(0).choice(len(good), size=40, replace=False)
    for i in [0, 20, 60, len(good) - 1, *positions]:  # header, digests, payload
        data = bytearray(good)
        data[i] ^= 0x01
        (tmp_path / "checkpoint.pt").write_bytes(bytes(data))
        with pytest.raises(checkpoint.CheckpointError, match=r"checkpoint.pt: corrupt checkpoint"):
            jobdir.prepare(tmp_path, CONFIG)
        assert (tmp_path / "log.mcap").exists() and not (tmp_path / "log.resume.mcap").exists()
