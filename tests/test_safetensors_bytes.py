"""Why pbrl writes its safetensors bytes itself (pbrl/job/artifacts.py `_safetensors`): the same run must
give the same log, attachments included, and the `safetensors` package does not give the same bytes
for the same tensors in two processes (its metadata map is a Rust HashMap, serialized in the
process's random order). If this first test ever fails, the package has become deterministic and
could replace the writer (its tensor order differs from ours, so old and new bytes would differ)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from pbrl.job import artifacts

ROOT = Path(__file__).resolve().parents[1]

PACKAGE = """
import hashlib, numpy as np, safetensors.numpy as st
tensors = {"population": np.arange(12, dtype=np.float32).reshape(3, 4), "policy_ids": np.arange(3), "signals": np.ones(3)}
print(hashlib.sha256(st.save(tensors, metadata={f"key{i}": str(i) for i in range(12)})).hexdigest())
"""

OURS = """
import hashlib, numpy as np
from pbrl.job import artifacts
population = np.arange(12, dtype=np.float32).reshape(3, 4)
info = {f"key{i}": str(i) for i in range(12)}
data = artifacts.encode(7, True, population, np.arange(3), np.ones(3), info, {"head.weight": np.ones((1, 4), np.float32)})
print(hashlib.sha256(data).hexdigest())
"""


def _digests(code: str, n: int) -> set[str]:
    out = set()
    for seed in range(n):
        env = {
            **os.environ,
            "PYTHONHASHSEED": str(seed),
            "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]),
        }
        out.add(
            subprocess.run(
                [sys.executable, "-c", code], capture_output=True, text=True, check=True, env=env
            ).stdout.strip()
        )
    return out


@pytest.mark.slow
def test_the_safetensors_package_gives_other_bytes_in_other_processes():
    pytest.importorskip("safetensors")
    assert len(_digests(PACKAGE, 4)) > 1


@pytest.mark.slow
def test_our_bytes_are_the_same_in_every_process():
    assert len(_digests(OURS, 2)) == 1


def test_the_package_reads_our_bytes_back_exactly():
    st = pytest.importorskip("safetensors.numpy")
    tensors = {
        "b": np.arange(6, dtype=np.float32).reshape(2, 3),
        "a": np.arange(3, dtype=np.int64),
        "c": np.full(5, 0.25),
    }
    data = artifacts._safetensors(tensors, {"z": "1", "y": "2"})
    back = st.load(data)
    assert back.keys() == tensors.keys()
    for name, value in tensors.items():
        assert back[name].dtype == value.dtype and np.array_equal(back[name], value)
    # the order the tensors and metadata come in does not change the bytes
    assert artifacts._safetensors(dict(reversed(tensors.items())), {"y": "2", "z": "1"}) == data
