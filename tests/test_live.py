"""log.live=rerun: the run streams its metrics and each generation's best eval episode to Rerun, with
the replay's entity paths, and its log is the same as without the live view."""

from __future__ import annotations

from collections import defaultdict

import numpy as np
import pytest
import rerun
from helpers import compose_run, messages

from pbrl.loop import run
from pbrl.viz import live, viewer

GENERATIONS = 3


def _entities(path):
    reader = rerun.chunk.RrdReader(path)
    (recording,) = reader.recordings()
    rows, chunks = defaultdict(int), defaultdict(list)
    for chunk in reader.stream(store=recording).collect().stream().to_chunks():
        if not chunk.is_static:
            rows[chunk.entity_path] += chunk.num_rows
            chunks[chunk.entity_path].append(chunk)
    return recording.recording_id, rows, chunks, len(reader.blueprints())


@pytest.mark.parametrize("task", ["copy_memory", "pendulum_xy"])
@pytest.mark.slow
def test_live_stream_matches_the_log(tmp_path, task):
    base = [f"task={task}", "condition=return_model", f"budget.episodes={32 * GENERATIONS}", "seed=2"]
    sink = tmp_path / "live.rrd"
    run(compose_run(base + ["log.live=rerun", f"log.live_addr={sink}"]), tmp_path / "live")
    run(compose_run(base), tmp_path / "plain")
    scan_live, with_live = messages(tmp_path / "live" / "log.mcap")
    _, without = messages(tmp_path / "plain" / "log.mcap")
    assert with_live == without  # the live view changes nothing in the log

    rec_id, rows, chunks, blueprints = _entities(sink)
    assert rec_id == viewer.recording_id(task, "return_model", 2)
    assert blueprints >= 1
    for entity in ("mean_best8", "loss", "accuracy"):
        assert rows[f"/metrics/{entity}"] == GENERATIONS
    steps = 7 if task == "copy_memory" else 200
    evals = [e for e in with_live["/episode"] if e["role"] == "eval"]
    for g in range(GENERATIONS):
        best = min((e for e in evals if e["generation"] == g), key=lambda e: e["episode"])  # slot 0: the top policy
        entity = f"/eval/gen{g:05d}/ep0"
        if task == "pendulum_xy":
            assert rows[entity] == steps and rows[f"{entity}/bob"] == steps
            batch = chunks[f"{entity}/bob"][0].to_record_batch()
            positions = np.array(batch.column("Points2D:positions").to_pylist()).reshape(-1, 2)
            obs = np.asarray(best["observations"], dtype=np.float32).reshape(steps, 2)
            np.testing.assert_allclose(positions, np.stack([-obs[:, 1], -obs[:, 0]], axis=1), atol=1e-6)
        else:
            assert rows[f"{entity}/observation"] == steps and rows[f"{entity}/action"] == steps
    # The streamed mean-of-best-8 values are the logged ones.
    batch = chunks["/metrics/mean_best8"]
    values = sorted(
        (int(g), float(v[0]))
        for c in batch
        for g, v in zip(
            c.to_record_batch().column("generation").to_pylist(),
            c.to_record_batch().column("Scalars:scalars").to_pylist(),
        )
    )
    assert [v for _, v in values] == pytest.approx([m["mean_best8"] for m in with_live["/generation"]], rel=1e-12)


def test_tabs_are_the_replays_auto_selection():
    from analysis.commands import selection

    for n in (3, 20, 200, 3125):
        assert live.tab_generations(n) == selection.select("auto", list(range(n)))
