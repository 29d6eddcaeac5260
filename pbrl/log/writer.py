"""The run's MCAP log: every episode, preference, model round and generation, as protobuf.

The file is opened exclusively, so an existing log is never overwritten. `flush` closes the chunk
in progress; the loop calls it once per generation, so a killed run leaves a readable prefix.
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from google.protobuf import descriptor_pb2
from mcap.writer import CompressionType, Writer

from pbrl.log import schema
from pbrl.log.reader import LogError, iter_log, seal


def schema_data(message_class: type) -> bytes:
    """The MCAP protobuf schema of a message class: a serialized FileDescriptorSet of its .proto file
    after the files it imports (depth first, each once), the layout mcap_protobuf writes."""
    files = descriptor_pb2.FileDescriptorSet()
    seen: set[str] = set()

    def add(file) -> None:
        for dep in file.dependencies:
            if dep.name not in seen:
                seen.add(dep.name)
                add(dep)
        file.CopyToProto(files.file.add())

    add(message_class.DESCRIPTOR.file)
    return files.SerializeToString()


def _field_numbers() -> dict[str, int]:
    _, fields = schema.TOPICS["/episode"]
    return {name: number for number, (name, _) in enumerate(fields, start=1)}


_NUMBERS = _field_numbers()
_OBSERVATIONS, _ACTIONS, _REWARDS, _FINAL = (
    _NUMBERS[f] for f in ("observations", "actions", "rewards", "final_observation")
)
# Serialization splices the arrays between the fields before and after them, in field order.
assert list(_NUMBERS.values()) == list(range(1, len(_NUMBERS) + 1))
assert (_OBSERVATIONS, _ACTIONS, _REWARDS) == (
    _NUMBERS["act_dim"] + 1,
    _NUMBERS["act_dim"] + 2,
    _NUMBERS["act_dim"] + 3,
)
assert _NUMBERS["true_return"] == _REWARDS + 1 and _FINAL == _REWARDS + 4 and len(_NUMBERS) == _FINAL


def _float32_rows(x: np.ndarray, n: int) -> np.ndarray:
    """(N, ...) -> (N, -1) little-endian float32, C-contiguous (no copy when it already is)."""
    return np.ascontiguousarray(x, dtype="<f4").reshape(n, -1)


def _varint(value: int) -> bytes:
    out = bytearray()
    while value > 0x7F:
        out.append((value & 0x7F) | 0x80)
        value >>= 7
    out.append(value)
    return bytes(out)


def _packed_floats(field_number: int, values: np.ndarray) -> bytes:
    """A packed repeated float field as protobuf writes it: tag (wire type 2), byte length, the
    little-endian float32 values; nothing for an empty array (proto3 omits it)."""
    if values.size == 0:
        return b""
    data = values.tobytes()
    key = (field_number, len(data))
    prefix = _PREFIXES.get(key)
    if prefix is None:
        prefix = _PREFIXES[key] = _varint((field_number << 3) | 2) + _varint(len(data))
    return prefix + data


_PREFIXES: dict[tuple[int, int], bytes] = {}


_COMPRESSION = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "none": CompressionType.NONE}


def protobuf_channel(writer: Writer, topic: str, message_class: type) -> int:
    """Register `message_class`'s protobuf schema (`schema_data`) and a channel for `topic` with
    mcap's Writer; the channel id."""
    schema_id = writer.register_schema(
        name=message_class.DESCRIPTOR.full_name, encoding="protobuf", data=schema_data(message_class)
    )
    return writer.register_channel(topic=topic, message_encoding="protobuf", schema_id=schema_id)


@dataclass(frozen=True, kw_only=True)
class EpisodeRecords:
    """N episodes of one generation and role, as `RunLog.episodes` logs them (one /episode each)."""

    first_index: int  # the first episode's global index; the others follow it
    generation: int
    role: str  # child | parent | eval
    obs: np.ndarray  # (N, T, obs_dim)
    actions: np.ndarray  # (N, T, act_dim)
    rewards: np.ndarray  # (N, T)
    returns: np.ndarray  # (N,) true returns
    seeds: np.ndarray  # (N,) reset seeds
    policy_ids: np.ndarray  # (N,)
    parent_ids: np.ndarray  # (N,) -1 for none
    predicted: np.ndarray  # (N,) the mean predicted return; NaN without a model
    signal: np.ndarray  # (N,) the selection signal; NaN for eval episodes
    lengths: np.ndarray | None = None  # (N,) each episode's real steps (rows past them are padding); None: all T
    final_obs: np.ndarray | None = None  # (N, obs_dim) O_T of each episode; None: not logged (schema < 3)


class RunLog:
    """Writes through mcap's public Writer: each topic's protobuf schema and channel are registered
    on its first message (so in first-use order, as mcap_protobuf's Writer does), every message is
    serialized here."""

    def __init__(self, path: Path, metadata: dict[str, str], chunk_size: int = 1 << 20, compression: str = "zstd"):
        self.path = Path(path)
        self._file = open(self.path, "xb")  # FileExistsError rather than overwrite
        self._mcap = Writer(self._file, chunk_size=chunk_size, compression=_COMPRESSION[compression])
        self._mcap.start()
        self._mcap.add_metadata("pbrl", seal("pbrl", metadata))  # a digest: metadata records carry no CRC
        self._channel_ids: dict[str, int] = {}
        self.counts = dict.fromkeys(schema.TOPICS, 0)
        self.listeners: list = []  # e.g. pbrl.viz.live.LiveView: told of eval episodes, model rounds, generations as written

    def _channel(self, topic: str) -> int:
        channel = self._channel_ids.get(topic)
        if channel is None:
            channel = self._channel_ids[topic] = protobuf_channel(self._mcap, topic, schema.MESSAGES[topic])
        return channel

    def _write(self, topic: str, message, log_time: int | None = None) -> None:
        if type(message) is not schema.MESSAGES[topic]:
            raise TypeError(
                f"topic {topic!r} holds {schema.MESSAGES[topic].DESCRIPTOR.full_name}, not {type(message).__name__}"
            )
        now = time.time_ns() if log_time is None else log_time  # a copied message keeps its time
        self._mcap.add_message(self._channel(topic), now, message.SerializeToString(), now, self.counts[topic])
        self.counts[topic] += 1

    def episodes(self, records: EpisodeRecords) -> None:
        """One /episode message per row of `records` (its fields give the shapes).

        Each message is the bytes ``schema.Episode(...).SerializeToString()`` gives, built without
        turning the arrays into Python floats: the scalar fields go through protobuf, the four
        packed float arrays are spliced in as their little-endian float32 bytes (`_packed_floats`).
        """
        rec = records
        first_index, generation, role, lengths = rec.first_index, rec.generation, rec.role, rec.lengths
        obs, actions, rewards, final_obs = rec.obs, rec.actions, rec.rewards, rec.final_obs
        n, steps, obs_dim = obs.shape
        act_dim = actions.shape[2]
        obs, actions, rewards = (_float32_rows(x, n) for x in (obs, actions, rewards))
        final_obs = np.empty((n, 0), dtype="<f4") if final_obs is None else _float32_rows(final_obs, n)
        # Two messages reused for every row: setting a field costs far less than building one.
        head = schema.Episode(generation=generation, role=role, steps=steps, obs_dim=obs_dim, act_dim=act_dim)
        tail = schema.Episode()
        ints = [[int(x) for x in np.asarray(a)[:n].tolist()] for a in (rec.policy_ids, rec.parent_ids, rec.seeds)]
        floats = [np.asarray(a, dtype=np.float64)[:n].tolist() for a in (rec.returns, rec.predicted, rec.signal)]
        full = lengths is None or bool((np.asarray(lengths)[:n] == steps).all())
        channel, sequence, add = self._channel("/episode"), self.counts["/episode"], self._mcap.add_message
        for i, (policy_id, parent_id, seed, true_return, predicted_return, selection_signal) in enumerate(
            zip(*ints, *floats)
        ):
            head.episode, head.policy_id, head.parent_id, head.reset_seed = first_index + i, policy_id, parent_id, seed
            tail.true_return, tail.predicted_return, tail.selection_signal = (
                true_return,
                predicted_return,
                selection_signal,
            )
            if full:
                o, a, r = obs[i], actions[i], rewards[i]
            else:
                t = head.steps = int(lengths[i])
                o, a, r = obs[i, : t * obs_dim], actions[i, : t * act_dim], rewards[i, :t]
            data = b"".join(
                (
                    head.SerializeToString(),
                    _packed_floats(_OBSERVATIONS, o),
                    _packed_floats(_ACTIONS, a),
                    _packed_floats(_REWARDS, r),
                    tail.SerializeToString(),
                    _packed_floats(_FINAL, final_obs[i]),
                )
            )
            now = time.time_ns()
            add(channel, now, data, now, sequence + i)
        self.counts["/episode"] = sequence + n
        if self.listeners and role == "eval":  # the first eval episode: the top policy's
            t = steps if full else int(lengths[0])
            for listener in self.listeners:
                listener.on_eval(
                    generation,
                    first_index,
                    n,
                    obs[0, : t * obs_dim].reshape(t, obs_dim),
                    actions[0, : t * act_dim].reshape(t, act_dim),
                    floats[0][0],
                    rewards[0, :t],
                )

    def copy_prefix(self, source: Path, before_generation: int) -> None:
        """Copy the messages of generations < before_generation from another log (a resume; its
        attachments are pbrl.job.artifacts' to copy).

        The source is read with CRC validation and in generation order, so reading stops at the first
        later message; LogError naming it if it holds fewer generations (cut or damaged before)."""
        for topic, message, log_time in iter_log(source, classes=schema.MESSAGES):
            if message.generation >= before_generation:
                break
            self._write(topic, message, log_time)
        if self.counts["/generation"] != before_generation:
            raise LogError(
                f"{source}: holds {self.counts['/generation']} intact generations, not the {before_generation} to copy"
            )

    def attach(self, name: str, data: bytes, media_type: str = "application/x-safetensors") -> None:
        """An MCAP attachment (`pbrl.job.artifacts`): the chunk in progress is closed first, the file flushed after."""
        self._mcap.flush()
        self._mcap.add_attachment(create_time=0, log_time=0, name=name, media_type=media_type, data=data)
        self._file.flush()

    def preference(self, **fields) -> None:
        self._write("/preference", schema.Preference(**fields))

    def ranking(self, **fields) -> None:
        self._write("/ranking", schema.Ranking(**fields))

    def model_round(self, **fields) -> None:
        self._write("/model", schema.ModelRound(**fields))
        for listener in self.listeners:
            listener.on_model_round(fields)

    def generation(self, **fields) -> None:
        self._write("/generation", schema.Generation(**fields))
        for listener in self.listeners:
            listener.on_generation(fields)

    def flush(self) -> None:
        """Close the chunk in progress and write out everything buffered (no fsync)."""
        self._mcap.flush()

    def sync(self) -> None:
        """`flush`, then fsync: what precedes a checkpoint survives a power loss, not only a kill."""
        self.flush()
        os.fsync(self._file.fileno())

    def close(self, status: str, **info: str) -> None:
        """Finish the file with a `pbrl_end` metadata record: status is `complete` only when the
        run did its whole budget (`interrupted` or `failed` otherwise, with a reason)."""
        self._mcap.add_metadata(
            "pbrl_end", seal("pbrl_end", {"status": status, **{k: str(v) for k, v in info.items()}})
        )
        self._mcap.finish()
        self._file.close()
