"""RunLog.episodes writes the very bytes protobuf would serialize for each /episode message."""

import math

import numpy as np
from mcap.reader import make_reader

from pbrl.log import schema
from pbrl.log.writer import EpisodeRecords, RunLog


def _reference(rec: EpisodeRecords):
    obs, actions, final_obs = rec.obs, rec.actions, rec.final_obs
    n, steps, obs_dim = obs.shape
    final = [[] for _ in range(n)] if final_obs is None else final_obs.tolist()
    return [
        schema.Episode(
            episode=rec.first_index + i,
            generation=rec.generation,
            role=rec.role,
            policy_id=int(rec.policy_ids[i]),
            parent_id=int(rec.parent_ids[i]),
            reset_seed=int(rec.seeds[i]),
            steps=steps,
            obs_dim=obs_dim,
            act_dim=actions.shape[2],
            observations=obs[i].reshape(-1).tolist(),
            actions=actions[i].reshape(-1).tolist(),
            rewards=rec.rewards[i].tolist(),
            true_return=float(rec.returns[i]),
            predicted_return=float(rec.predicted[i]),
            selection_signal=float(rec.signal[i]),
            final_observation=final[i],
        ).SerializeToString()
        for i in range(n)
    ]


def test_episode_bytes_equal_protobuf_serialization(tmp_path):
    rng = np.random.default_rng(0)
    calls = []
    for steps, obs_dim in ((200, 2), (7, 1), (0, 1), (1, 3)):
        n = 5
        obs = rng.standard_normal((n, steps, obs_dim)).astype(np.float32)
        actions = rng.uniform(-2, 2, (n, steps, 1)).astype(np.float32)
        rewards = rng.standard_normal((n, steps)).astype(np.float32)
        if steps:
            obs[0, 0, 0], rewards[1, 0], actions[2, 0, 0] = -0.0, np.inf, np.nan
        returns = np.array([0.0, -0.0, -1.5, math.inf, 1e300])
        predicted = np.array([math.nan, 0.0, 2.5, -3.0, 0.0])
        calls.append(
            EpisodeRecords(
                first_index=7 * len(calls),
                generation=len(calls),
                role=("child", "parent", "eval", "")[len(calls)],
                obs=obs,
                actions=actions,
                rewards=rewards,
                returns=returns,
                seeds=np.array([0, 1, 2**31 - 1, 5, 6]),
                policy_ids=np.array([0, 17, 2**40, 3, 4]),
                parent_ids=np.array([-1, 0, 5, -1, 2**40]),
                predicted=predicted,
                signal=predicted[::-1].copy(),
                lengths=None,
                final_obs=None if len(calls) % 2 else rng.standard_normal((n, obs_dim)).astype(np.float32),
            )
        )
    log = RunLog(tmp_path / "a.mcap", {})
    for records in calls:
        log.episodes(records)
    log.close("complete")
    with open(tmp_path / "a.mcap", "rb") as f:
        written = [m.data for _, _, m in make_reader(f).iter_messages(topics=["/episode"])]
    expected = [data for records in calls for data in _reference(records)]
    assert written == expected
