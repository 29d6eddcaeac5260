"""Same config and seed, same log: 14 short runs (every condition on both tasks, rankings, graded
pairs, a noisy teacher with ensemble queries, a gymnasium preset) against the digests recorded
before the restructure of issue 27 (tests/data/log_digests.json, `python tests/log_digests.py record`).
A change that alters a log must say so, regenerate results/ and record the digests again."""

import json

import pytest
from log_digests import DIGESTS, RUNS, run_all

WANT = json.loads(DIGESTS.read_text())


def test_every_recorded_run_is_still_in_the_set():
    assert sorted(WANT) == sorted(RUNS)


@pytest.mark.slow
def test_logs_are_unchanged(tmp_path):
    got = run_all(tmp_path)
    for name in RUNS:
        assert got[name]["messages"] == WANT[name]["messages"], name
        assert got[name]["sha256"] == WANT[name]["sha256"], f"{name}: the messages changed"
        assert got[name]["metadata"] == WANT[name]["metadata"], f"{name}: the metadata changed"
