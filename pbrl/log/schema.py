"""Protobuf schemas of the MCAP log, one message type per topic.

Built from field lists at import time (no protoc step); the writer stores each schema in the
file, so any MCAP reader with protobuf support decodes the log without this package.
Arrays are packed repeated floats, row-major: observations hold steps * obs_dim values.
"""

from __future__ import annotations

from google.protobuf import descriptor_pb2, descriptor_pool, message_factory

PACKAGE = "pbrl.log"
SCHEMA_VERSION = "4"  # 2: /preference gained oracle_label, source, query_score, response_s, labeler; 3: /episode.final_observation, metadata model_input; 4: /ranking, /preference.grade
# What a version-1 log lacks, and the value analysis reads for it (analysis/load.py).
V1_DEFAULTS: dict[str, dict[str, object]] = {
    "/preference": {
        "oracle_label": None,
        "source": "synthetic",
        "query_score": float("nan"),
        "response_s": float("nan"),
        "labeler": "",
    },
}  # oracle_label None: the same as label (version 1 had only the perfect teacher)
V4_ADDED: dict[str, dict[str, object]] = {"/preference": {"grade": 0}}  # what logs before version 4 lack (0: no grade)


def missing_fields(version: str) -> dict[str, dict[str, object]]:
    """topic -> {field: the value analysis reads} for the fields a log of schema `version` lacks."""
    out: dict[str, dict[str, object]] = {}
    for added, since in ((V1_DEFAULTS, 2), (V4_ADDED, 4)):
        if int(version) < since:
            for topic, fields in added.items():
                out.setdefault(topic, {}).update(fields)
    return out


_F = descriptor_pb2.FieldDescriptorProto
PROTO_TYPES = {  # each field kind's protobuf type (repeated for `[]`)
    "uint64": _F.TYPE_UINT64,
    "int64": _F.TYPE_INT64,
    "uint32": _F.TYPE_UINT32,
    "double": _F.TYPE_DOUBLE,
    "string": _F.TYPE_STRING,
    "bool": _F.TYPE_BOOL,
    "float[]": _F.TYPE_FLOAT,
    "uint64[]": _F.TYPE_UINT64,
    "uint32[]": _F.TYPE_UINT32,
    "double[]": _F.TYPE_DOUBLE,
}

# topic -> (message name, [(field, type)]). Field numbers follow list order; append only.
TOPICS: dict[str, tuple[str, list[tuple[str, str]]]] = {
    "/episode": (
        "Episode",
        [
            ("episode", "uint64"),  # global index over all episodes of the run, eval included
            ("generation", "uint64"),  # the generation the episode was played in (from 0)
            ("role", "string"),  # child | parent | eval
            ("policy_id", "uint64"),  # unique per individual; a child gets a new one
            ("parent_id", "int64"),  # the id a child was copied from; -1 for parent and eval
            ("reset_seed", "uint64"),  # the seed the env was reset with: with the actions, the episode replays from it
            ("steps", "uint32"),  # the episode's length T (a gymnasium task's episodes may end early)
            ("obs_dim", "uint32"),  # observation values per step, as the policy and the model see them
            ("act_dim", "uint32"),  # action values per step (a Discrete action is one-hot)
            ("observations", "float[]"),  # steps * obs_dim: O_0 .. O_{T-1}, the inputs of A_0 .. A_{T-1}
            ("actions", "float[]"),  # steps * act_dim, as applied (clipped to the action space)
            ("rewards", "float[]"),  # steps: R_1 .. R_T
            ("true_return", "double"),  # sum of rewards, accumulated in float64
            (
                "predicted_return",
                "double",
            ),  # the model that selected this generation (eval episodes too); NaN without a model
            ("selection_signal", "double"),  # what the GA ranked this episode by; NaN for eval
            (
                "final_observation",
                "float[]",
            ),  # obs_dim: O_T, what the last action led to (terminal for an early end); empty before version 3
        ],
    ),
    "/preference": (
        "Preference",
        [
            ("preference", "uint64"),  # index over the run
            ("generation", "uint64"),  # the generation whose training episodes were compared
            ("episode_a", "uint64"),  # the first episode shown (its `/episode` index)
            ("episode_b", "uint64"),  # the second episode shown
            ("label", "string"),  # what the teacher said: first | second | tie | skip (skip: never trained on)
            ("prob_first", "double"),  # the model's P(a > b) at the moment of asking (members' mean returns)
            ("return_a", "double"),  # the first episode's true return
            ("return_b", "double"),  # the second episode's true return
            ("oracle_label", "string"),  # what the perfect teacher says from the true returns: first | second | tie
            ("source", "string"),  # synthetic | human
            ("query_score", "double"),  # the query method's score for the pair; NaN for a uniform draw
            ("response_s", "double"),  # seconds a person took to answer; NaN for synthetic
            ("labeler", "string"),  # who answered (human teacher); "" for synthetic
            (
                "grade",
                "uint32",
            ),  # teacher.grades: the answer's strength, 1 (weakest) .. G; 0 for none (ungraded, tie, skip)
        ],
    ),
    "/model": (
        "ModelRound",
        [
            ("round", "uint64"),  # one round per generation: the queries, then the training steps
            ("generation", "uint64"),  # the generation the round followed
            ("episodes", "uint64"),  # training episodes so far
            ("preferences", "uint64"),  # preferences asked so far (= buffer size + skipped)
            ("queries", "uint32"),  # preferences asked this round (skips included)
            (
                "fresh_accuracy",
                "double",
            ),  # accuracy on this round's queries (against the given labels) before training on them
            (
                "loss",
                "double",
            ),  # mean loss over this round's minibatches and the ensemble's members (Bradley-Terry; Plackett-Luce / implied pairs / ordinal for rankings and grades)
            ("train_accuracy", "double"),  # accuracy on this round's minibatches from the buffer
            ("steps", "uint32"),  # gradient steps this round
            (
                "decision",
                "string",
            ),  # why asking stopped: patience | max_per_generation (early_stopping), fixed_rate | anneal
            ("streak", "uint32"),  # consecutive correct fresh predictions when it stopped
        ],
    ),
    "/generation": (
        "Generation",
        [
            ("generation", "uint64"),  # from 0
            ("episodes", "uint64"),  # training episodes so far, this generation included
            ("preferences", "uint64"),  # preferences asked so far, skips included
            ("mean_best8", "double"),  # mean true return of the eval episodes of the n_best policies
            ("best_signal", "double"),  # highest selection signal among the kept population
            ("mean_signal", "double"),  # mean selection signal of the kept population
            ("eval_episodes", "uint32"),  # evaluation episodes played this generation
        ],
    ),
    "/ranking": (  # query.k > 2 (pbrl/shapes): one message per ranking query, in place of /preference
        "Ranking",
        [
            ("preference", "uint64"),  # the query's index over the run (the counter /preference uses for pairs)
            ("generation", "uint64"),  # the generation whose training episodes were ranked
            ("episodes", "uint64[]"),  # the k episodes' global indices, in the order shown (positions 0 .. k-1)
            ("label", "string"),  # ranked | skip (skip: never trained on)
            ("order", "uint32[]"),  # the ranked positions, best first (all k, or the top ones of a top-m answer)
            ("groups", "uint32[]"),  # per entry of order: its tie group, 0 = best; equal numbers are equal episodes
            ("returns", "double[]"),  # true returns, per position
            ("oracle_order", "uint32[]"),  # the perfect teacher's order of all k positions (by true return)
            ("oracle_groups", "uint32[]"),  # its tie groups (equal true returns)
            ("predicted", "double[]"),  # the model's predicted returns per position when asked (members' mean)
            ("top", "uint32"),  # query.top asked for; 0 = a full ranking
            ("source", "string"),  # synthetic | human
            ("query_score", "double"),  # the query method's score for the set; NaN for a uniform draw
            ("response_s", "double"),  # seconds a person took; NaN for synthetic
            ("labeler", "string"),  # who answered; "" for synthetic
        ],
    ),
}


# The metadata records, key -> meaning; every value is a string. `pbrl` is written first (so a
# truncated log has it) by pbrl.loop.metadata, `pbrl_end` when the file is closed (RunLog.close).
METADATA: dict[str, str] = {
    "pbrl_version": "the version of pbrl that wrote the log",
    "schema_version": "this schema's version (`SCHEMA_VERSION`)",
    "config": "the resolved run config as JSON (`pbrl.config.RunConfig`)",
    "task": "`task.name`",
    "condition": "`condition.name`",
    "seed": "`seed`",
    "selection": "`condition.selection`: model or true_return",
    "history": "the policy's history length H (`condition.history`, else `task.history`)",
    "kernel_size": "the trained TCN's kernel size K; empty without a model",
    "model_channels": "the trained TCN's channels C; empty without a model",
    "model_levels": "the trained TCN's levels L; empty without a model",
    "policy_params": "parameters of one policy",
    "model_params": "parameters of one ensemble member; empty without a model",
    "receptive_field": "the steps one output of the TCN sees, 2(K - 1)(2^L - 1) + 1; empty without a model",
    "receptive_field_table1": "the paper's Table 1 formula, (K - 1)(2^L - 1) + 1; empty without a model",
    "ensemble": "`model.ensemble` (members K); empty without a model",
    "model_input": "`model.input`: `paper` or `obs_action` (pbrl.models.model_input); empty without a model; absent before version 3 (read as `obs_action`)",
    "teacher": "`teacher.name`",
    "query": "`query.name`",
    "schedule": "`schedule.name`",
    "steps_per_episode": "the longest episode (every episode, for the built-in tasks)",
    "choices": "the choices the paper leaves open, as JSON (`pbrl.loop.CHOICES`)",
}
END_METADATA: dict[str, str] = {
    "status": "complete (the whole budget), interrupted (SIGTERM, Ctrl-C) or failed",
    "generations": "generations completed",
    "reason": "why an interrupted or failed run stopped: the signal, or the error",
}


def _build() -> dict[str, type]:
    file = descriptor_pb2.FileDescriptorProto(name="pbrl_log.proto", package=PACKAGE, syntax="proto3")
    for name, fields in TOPICS.values():
        msg = file.message_type.add(name=name)
        for number, (field, kind) in enumerate(fields, start=1):
            label = _F.LABEL_REPEATED if kind.endswith("[]") else _F.LABEL_OPTIONAL
            msg.field.add(name=field, number=number, type=PROTO_TYPES[kind], label=label)
    pool = descriptor_pool.DescriptorPool()
    pool.Add(file)
    return {
        topic: message_factory.GetMessageClass(pool.FindMessageTypeByName(f"{PACKAGE}.{name}"))
        for topic, (name, _) in TOPICS.items()
    }


MESSAGES: dict[str, type] = _build()
Episode, Preference, ModelRound, Generation, Ranking = (
    MESSAGES[t] for t in ("/episode", "/preference", "/model", "/generation", "/ranking")
)
