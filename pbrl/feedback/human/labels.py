"""The labels file of `analysis.label`: a person's answers to pairs of saved logs, as MCAP.

One `/label` message per answer (protobuf, schema stored in the file, like the run logs), each
pointing back to its source log's episode indices; metadata `pbrl_labels` first, `pbrl_end` when
the file is closed. Every answer is flushed the moment it arrives, so a killed session keeps them;
a file with an answer that could not be written (`add` raised) is closed `failed`, never `complete`.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

from google.protobuf import descriptor_pb2, descriptor_pool, message_factory
from mcap.writer import CompressionType, Writer

from pbrl.log.reader import seal
from pbrl.log.schema import PROTO_TYPES
from pbrl.log.writer import protobuf_channel

TOPIC = "/label"
VERSION = "1"
FIELDS: list[tuple[str, str]] = [  # field numbers follow list order; append only
    ("label_index", "uint64"),  # order of answering in this file
    ("source_log", "string"),  # path of the log the pair comes from, as given on the command line
    ("run", "string"),  # that run's folder relative to the folder searched
    ("task", "string"),
    ("condition", "string"),
    ("seed", "uint64"),
    ("pairs", "string"),  # queries (a pair the run asked) | random (two training episodes of one generation)
    ("preference", "int64"),  # the source log's /preference index; -1 for a random pair
    ("generation", "uint64"),
    ("episode_a", "uint64"),  # the source log's /episode indices: a = left, b = right
    ("episode_b", "uint64"),
    ("label", "string"),  # the person's answer: first | second | tie | skip
    ("oracle_label", "string"),  # the perfect teacher from the true returns: first | second | tie
    ("run_label", "string"),  # what the run's teacher said for this query; "" for a random pair
    (
        "prob_first",
        "double",
    ),  # the source model's P(a > b) (logged, or from the logged predicted returns); NaN without a model
    ("return_a", "double"),
    ("return_b", "double"),
    ("response_s", "double"),  # seconds from the pair reaching a page to the answer
    ("labeler", "string"),
]


def _message_class() -> type:
    file = descriptor_pb2.FileDescriptorProto(name="pbrl_labels.proto", package="pbrl.labels", syntax="proto3")
    msg = file.message_type.add(name="Label")
    for number, (name, kind) in enumerate(FIELDS, start=1):
        msg.field.add(
            name=name, number=number, type=PROTO_TYPES[kind], label=descriptor_pb2.FieldDescriptorProto.LABEL_OPTIONAL
        )
    pool = descriptor_pool.DescriptorPool()
    pool.Add(file)
    return message_factory.GetMessageClass(pool.FindMessageTypeByName("pbrl.labels.Label"))


Label = _message_class()


class LabelsFile:
    """Write answers to a new file (opened exclusively: an existing file is never overwritten)."""

    def __init__(self, path: Path, metadata: dict[str, object]):
        self.path = Path(path)
        self._file = open(self.path, "xb")
        self._writer = Writer(self._file, compression=CompressionType.ZSTD)
        self._writer.start()
        self._channel: int | None = None  # registered with its schema on the first answer
        entries = {"version": VERSION, **{k: v if isinstance(v, str) else json.dumps(v) for k, v in metadata.items()}}
        self._writer.add_metadata("pbrl_labels", seal("pbrl_labels", entries))  # digest-sealed, as RunLog's records
        self.count = 0
        self.lost = ""  # why an answer could not be written; such a file is never closed `complete`

    def add(self, **fields) -> None:
        try:
            message = Label(label_index=self.count, **fields).SerializeToString()
        except Exception as err:  # e.g. a string that is not UTF-8: this answer is lost, so the file is not complete
            why = f"label {self.count} could not be written: {type(err).__name__}: {err}"
            self.lost = self.lost or why.encode("utf-8", "backslashreplace").decode()
            raise
        if self._channel is None:
            self._channel = protobuf_channel(self._writer, TOPIC, Label)
        now = time.time_ns()
        self._writer.add_message(self._channel, now, message, now, self.count)
        self.count += 1
        self._writer.flush()  # close the chunk and flush the file: the answer is on disk even if the session is killed

    def close(self, status: str, reason: str = "") -> None:
        if status == "complete" and self.lost:
            status, reason = "failed", self.lost
        self._writer.add_metadata(
            "pbrl_end", seal("pbrl_end", {"status": status, "labels": str(self.count), "reason": reason})
        )
        self._writer.finish()
        self._file.close()
