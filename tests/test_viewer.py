"""pbrl.viz.viewer: the one definition of the replay's and the live view's entities and blueprint."""

from __future__ import annotations

import numpy as np
import pytest
import rerun
import rerun as rr

from pbrl.viz import viewer


def _chunks(path):
    reader = rerun.chunk.RrdReader(path)
    (recording,) = reader.recordings()
    return {c.entity_path: c for c in reader.stream(store=recording).collect().stream().to_chunks() if not c.is_static}


def test_return_so_far_for_the_step_timeline(tmp_path):
    rec = rr.RecordingStream(viewer.APP_ID, recording_id="t")
    rec.save(tmp_path / "v.rrd")
    obs, act = np.zeros((7, 1), np.float32), np.zeros((7, 1), np.float32)
    rewards = np.array([0, -0.5, -0.25, -1, 0, -0.125, -0.5], dtype=np.float32)
    viewer.send_episode(rec, "copy_memory", 12, 0, obs, act, 100, float(rewards.sum()), rewards)
    rec.flush()
    rec.disconnect()
    chunk = _chunks(tmp_path / "v.rrd")["/eval/gen00012/ep0/return"]
    values = np.array(chunk.to_record_batch().column("Scalars:scalars").to_pylist()).reshape(-1)
    assert values.tolist() == [0, -0.5, -0.75, -1.75, -1.75, -1.875, -2.375]  # by hand
    assert set(chunk.timeline_names) >= {"step", "generation", "episode"}


@pytest.mark.parametrize("timeline", ["generation", "step", "training_episodes", "episode"])
@pytest.mark.parametrize("task", ["copy_memory", "pendulum_xy"])
def test_blueprint_for_every_timeline(task, timeline):
    bp = viewer.blueprint(
        task, [0, 5, 9], list(viewer.SERIES), timeline, 7 if task == "copy_memory" else 200, 8, last_generation=9
    )
    assert isinstance(bp, rr.blueprint.Blueprint)
