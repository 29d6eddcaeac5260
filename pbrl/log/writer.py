"""The run's MCAP log: every episode, preference, model round and generation, as protobuf.

The file is opened exclusively, so an existing log is never overwritten. `flush` closes the chunk
in progress; the loop calls it once per generation, so a killed run leaves a readable prefix.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
from mcap.writer import CompressionType
from mcap_protobuf.writer import Writer

from pbrl.log import schema
from pbrl.log.reader import iter_log

_COMPRESSION = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "none": CompressionType.NONE}


class RunLog:
    def __init__(self, path: Path, metadata: dict[str, str], chunk_size: int = 1 << 20, compression: str = "zstd"):
        self.path = Path(path)
        self._file = open(self.path, "xb")  # FileExistsError rather than overwrite
        self._writer = Writer(self._file, chunk_size=chunk_size, compression=_COMPRESSION[compression])
        self._writer.add_metadata("pbrl", metadata)
        self.counts = dict.fromkeys(schema.TOPICS, 0)

    def _write(self, topic: str, message) -> None:
        now = time.time_ns()
        self._writer.write_message(topic, message, log_time=now, publish_time=now, sequence=self.counts[topic])
        self.counts[topic] += 1

    def episodes(
        self,
        first_index: int,
        generation: int,
        role: str,
        obs: np.ndarray,
        actions: np.ndarray,
        rewards: np.ndarray,
        returns: np.ndarray,
        seeds: np.ndarray,
        policy_ids: np.ndarray,
        parent_ids: np.ndarray,
        predicted: np.ndarray,
        signal: np.ndarray,
    ) -> None:
        """One /episode message per row. obs (N, T, obs_dim), actions (N, T, act_dim), rewards (N, T),
        the rest (N,)."""
        n, steps, obs_dim = obs.shape
        act_dim = actions.shape[2]
        obs, actions, rewards = obs.reshape(n, -1), actions.reshape(n, -1), rewards.reshape(n, -1)
        for i in range(n):
            self._write(
                "/episode",
                schema.Episode(
                    episode=first_index + i,
                    generation=generation,
                    role=role,
                    policy_id=int(policy_ids[i]),
                    parent_id=int(parent_ids[i]),
                    reset_seed=int(seeds[i]),
                    steps=steps,
                    obs_dim=obs_dim,
                    act_dim=act_dim,
                    observations=obs[i].tolist(),
                    actions=actions[i].tolist(),
                    rewards=rewards[i].tolist(),
                    true_return=float(returns[i]),
                    predicted_return=float(predicted[i]),
                    selection_signal=float(signal[i]),
                ),
            )

    def copy_prefix(self, source: Path, before_generation: int) -> None:
        """Copy the messages of generations < before_generation from another log (a resume)."""
        for topic, message, log_time in iter_log(source, classes=schema.MESSAGES):
            if message.generation < before_generation:
                self._writer.write_message(topic, message, log_time=log_time, publish_time=log_time, sequence=self.counts[topic])
                self.counts[topic] += 1

    def preference(self, **fields) -> None:
        self._write("/preference", schema.Preference(**fields))

    def model_round(self, **fields) -> None:
        self._write("/model", schema.ModelRound(**fields))

    def generation(self, **fields) -> None:
        self._write("/generation", schema.Generation(**fields))

    def flush(self) -> None:
        self._writer._writer.flush()  # mcap_protobuf's Writer does not expose mcap's flush
        self._file.flush()

    def close(self, status: str, **info: str) -> None:
        """Finish the file with a `pbrl_end` metadata record: status is `complete` only when the
        run did its whole budget (`interrupted` or `failed` otherwise, with a reason)."""
        self._writer.add_metadata("pbrl_end", {"status": status, **{k: str(v) for k, v in info.items()}})
        self._writer.finish()
        self._file.close()
