"""benchmarks.analysis_cache on one tiny log: every measurement present, the table's ratios from the
JSON's numbers, nothing written beside the log. Structure only, never wall times."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time

import pytest
from helpers import compose_run

from analysis.tables.cache import FOLDER
from benchmarks import analysis_cache
from pbrl.loop import run


def test_tree_rss_counts_a_child_process():
    mb200 = 200 * 2**20
    child = subprocess.Popen(
        [
            sys.executable,
            "-c",
            f"import time; b = bytearray({mb200}); b[::4096] = bytes(len(b[::4096])); time.sleep(60)",
        ]
    )
    try:
        deadline = time.time() + 30
        while analysis_cache._tree_rss(child.pid) < mb200:  # bytearray zero-fills: its pages are resident
            assert child.poll() is None and time.time() < deadline, "the child's 200 MB never showed"
            time.sleep(0.1)
        own = int(open("/proc/self/statm").read().split()[1]) * os.sysconf("SC_PAGE_SIZE")
        assert analysis_cache._tree_rss(os.getpid()) >= own + 0.95 * mb200
    finally:
        child.kill()
        child.wait()


@pytest.mark.slow
def test_one_call_measures_every_step(tmp_path):
    runs = tmp_path / "runs"
    run(compose_run(["task=copy_memory", "condition=true_return", "budget.episodes=64"]), runs / "a")
    out = tmp_path / "bench.json"
    assert analysis_cache.main([str(runs), "--json", str(out)]) == 0
    result = json.loads(out.read_text())
    assert list(result["best"]) == list(analysis_cache.STEPS)
    assert result["logs"] == 1 and result["cache_bytes"] > 0 and result["export_bytes"] > 0
    for step in analysis_cache.STEPS:
        (m,) = result["measurements"][step]
        assert m["wall_s"] > 0 and m["max_rss_mb"] > 0 and m["tree_rss_mb"] > 0
    table = out.with_suffix(".md").read_text()
    best = result["best"]
    ratio = best["report, warm"]["wall_s"] / best["report --no-cache"]["wall_s"]
    assert f"| report, warm | {best['report, warm']['wall_s']:.2f} | {ratio:.2f}x |" in table
    assert not (runs / "a" / FOLDER).exists()  # the cache went to a temporary folder
