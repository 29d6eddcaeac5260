"""Protobuf schemas of the MCAP log, one message type per topic.

Built from field lists at import time (no protoc step); the writer stores each schema in the
file, so any MCAP reader with protobuf support decodes the log without this package.
Arrays are packed repeated floats, row-major: observations hold steps * obs_dim values.
"""

from __future__ import annotations

from google.protobuf import descriptor_pb2, descriptor_pool, message_factory

PACKAGE = "pbrl.log"
SCHEMA_VERSION = "1"

_F = descriptor_pb2.FieldDescriptorProto
_TYPES = {
    "uint64": _F.TYPE_UINT64,
    "int64": _F.TYPE_INT64,
    "uint32": _F.TYPE_UINT32,
    "double": _F.TYPE_DOUBLE,
    "string": _F.TYPE_STRING,
    "bool": _F.TYPE_BOOL,
    "float[]": _F.TYPE_FLOAT,
}

# topic -> (message name, [(field, type)]). Field numbers follow list order; append only.
TOPICS: dict[str, tuple[str, list[tuple[str, str]]]] = {
    "/episode": (
        "Episode",
        [
            ("episode", "uint64"),  # global index over all episodes of the run, eval included
            ("generation", "uint64"),
            ("role", "string"),  # child | parent | eval
            ("policy_id", "uint64"),  # unique per individual; a child gets a new one
            ("parent_id", "int64"),  # the id a child was copied from; -1 for parent and eval
            ("reset_seed", "uint64"),
            ("steps", "uint32"),
            ("obs_dim", "uint32"),
            ("act_dim", "uint32"),
            ("observations", "float[]"),  # steps * obs_dim: O_0 .. O_{T-1}, the inputs of A_0 .. A_{T-1}
            ("actions", "float[]"),  # steps * act_dim, as applied (clipped to the action space)
            ("rewards", "float[]"),  # steps: R_1 .. R_T
            ("true_return", "double"),  # sum of rewards, accumulated in float64
            ("predicted_return", "double"),  # model conditions, child and parent; NaN otherwise
            ("selection_signal", "double"),  # what the GA ranked this episode by; NaN for eval
        ],
    ),
    "/preference": (
        "Preference",
        [
            ("preference", "uint64"),  # index over the run
            ("generation", "uint64"),
            ("episode_a", "uint64"),
            ("episode_b", "uint64"),
            ("label", "string"),  # first | second | tie
            ("prob_first", "double"),  # the model's P(a > b) at the moment of asking
            ("return_a", "double"),  # true returns the synthetic teacher compared
            ("return_b", "double"),
        ],
    ),
    "/model": (
        "ModelRound",
        [
            ("round", "uint64"),  # one round per generation: the queries, then the training steps
            ("generation", "uint64"),
            ("episodes", "uint64"),  # training episodes so far
            ("preferences", "uint64"),  # preferences so far (= buffer size)
            ("queries", "uint32"),  # preferences asked this round
            ("fresh_accuracy", "double"),  # accuracy on this round's queries before training on them
            ("loss", "double"),  # mean Bradley-Terry loss over this round's minibatches
            ("train_accuracy", "double"),  # accuracy on this round's minibatches from the buffer
            ("steps", "uint32"),  # gradient steps this round
            ("decision", "string"),  # why the schedule stopped asking: patience | max_per_generation
            ("streak", "uint32"),  # consecutive correct fresh predictions when it stopped
        ],
    ),
    "/generation": (
        "Generation",
        [
            ("generation", "uint64"),
            ("episodes", "uint64"),  # training episodes so far, this generation included
            ("preferences", "uint64"),
            ("mean_best8", "double"),  # mean true return of the eval episodes of the n_best policies
            ("best_signal", "double"),  # highest selection signal among the kept population
            ("mean_signal", "double"),  # mean selection signal of the kept population
            ("eval_episodes", "uint32"),
        ],
    ),
}


def _build() -> dict[str, type]:
    file = descriptor_pb2.FileDescriptorProto(name="pbrl_log.proto", package=PACKAGE, syntax="proto3")
    for name, fields in TOPICS.values():
        msg = file.message_type.add(name=name)
        for number, (field, kind) in enumerate(fields, start=1):
            label = _F.LABEL_REPEATED if kind.endswith("[]") else _F.LABEL_OPTIONAL
            msg.field.add(name=field, number=number, type=_TYPES[kind], label=label)
    pool = descriptor_pool.DescriptorPool()
    pool.Add(file)
    return {
        topic: message_factory.GetMessageClass(pool.FindMessageTypeByName(f"{PACKAGE}.{name}"))
        for topic, (name, _) in TOPICS.items()
    }


MESSAGES: dict[str, type] = _build()
Episode, Preference, ModelRound, Generation = (MESSAGES[t] for t in TOPICS)
