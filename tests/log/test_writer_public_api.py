"""RunLog writes through mcap's public Writer: checked against the peer libraries (mcap's reader,
mcap_protobuf's decoder and its own Writer) and against protobuf's serialization."""

import math
import shutil
import struct

import numpy as np
from helpers import write_tiny_log
from mcap.reader import make_reader
from mcap.records import Attachment, Chunk
from mcap.stream_reader import StreamReader
from mcap_protobuf.decoder import DecoderFactory
from mcap_protobuf.writer import Writer as ProtobufWriter

from pbrl.log import schema
from pbrl.log.writer import EpisodeRecords, RunLog

PREFERENCE = dict(
    preference=3,
    generation=1,
    episode_a=10,
    episode_b=11,
    label="second",
    prob_first=0.25,
    return_a=-3.5,
    return_b=-1.25,
    oracle_label="second",
    source="human",
    query_score=math.nan,
    response_s=2.5,
    labeler="ann",
)
MODEL = dict(
    round=1,
    generation=1,
    episodes=64,
    preferences=4,
    queries=2,
    fresh_accuracy=0.5,
    loss=0.69,
    train_accuracy=1.0,
    steps=8,
    decision="patience",
    streak=3,
)
RANKING = dict(
    preference=5,
    generation=1,
    episodes=[12, 10, 2**40, 11],
    label="ranked",
    order=[2, 0, 3],
    groups=[0, 1, 1],
    returns=[-1.5, 0.25, -0.0, 3.0],
    oracle_order=[3, 1, 2, 0],
    oracle_groups=[0, 1, 2, 3],
    predicted=[0.5, math.nan, -2.0, 1.0],
    top=3,
    source="synthetic",
    query_score=0.75,
    response_s=math.nan,
    labeler="",
)
GENERATION = dict(
    generation=1, episodes=64, preferences=4, mean_best8=-812.5, best_signal=-100.0, mean_signal=-300.0, eval_episodes=2
)


def _bits(x: float) -> bytes:
    return struct.pack("<d", x)  # NaN == NaN, -0.0 != 0.0


def _episodes(rng, n=4, steps=6, obs_dim=2):
    obs = rng.standard_normal((n, steps, obs_dim)).astype(np.float32)
    actions = rng.uniform(-2, 2, (n, steps, 1)).astype(np.float32)
    rewards = rng.standard_normal((n, steps)).astype(np.float32)
    return dict(
        obs=obs,
        actions=actions,
        rewards=rewards,
        returns=np.array([-1.5, 0.0, -0.0, 7.25])[:n],
        seeds=np.array([5, 0, 2**32 - 1, 9])[:n],
        policy_ids=np.array([1, 2, 3, 2**40])[:n],
        parent_ids=np.array([-1, 0, 7, -1])[:n],
        predicted=np.array([math.nan, 1.0, -2.0, math.inf])[:n],
        signal=np.array([0.5, math.nan, 0.0, -1.0])[:n],
    )


def _decoded(path) -> list[tuple[str, object, int, int]]:
    """(topic, message decoded by mcap_protobuf from the file's schemas, sequence, log_time), file order."""
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        return [
            (c.topic, m, msg.sequence, msg.log_time)
            for _, c, msg, m in reader.iter_decoded_messages(log_time_order=False)
        ]


def _assert_fields(message, expected: dict) -> None:
    """The decoded message holds exactly `expected`: every field given equal (bit for bit for
    doubles), every other field at its default."""
    for field in message.DESCRIPTOR.fields:
        value = getattr(message, field.name)
        want = expected.get(field.name)
        if field.is_repeated:
            got = np.array(value, np.float32)
            assert (
                got.tobytes()
                == (np.asarray([], np.float32) if want is None else np.asarray(want, np.float32)).tobytes()
            ), field.name
        elif field.type == field.TYPE_DOUBLE:
            assert _bits(value) == _bits(0.0 if want is None else want), field.name
        else:
            assert value == (type(value)() if want is None else want), field.name


def test_log_decodes_with_the_peer_library_to_the_fields_given(tmp_path):
    rng = np.random.default_rng(1)
    full, cut = _episodes(rng), _episodes(rng, n=3, steps=5, obs_dim=1)
    lengths = np.array([5, 2, 0])
    log = RunLog(tmp_path / "a.mcap", {"task": "t"})
    log.episodes(EpisodeRecords(first_index=0, generation=1, role="child", **full))
    log.episodes(EpisodeRecords(first_index=4, generation=1, role="eval", **cut, lengths=lengths))
    log.preference(**PREFERENCE)
    log.model_round(**MODEL)
    log.generation(**GENERATION)
    log.ranking(**RANKING)
    log.flush()
    log.close("complete")

    got = _decoded(tmp_path / "a.mcap")
    assert [(t, s) for t, _, s, _ in got] == [("/episode", i) for i in range(7)] + [
        ("/preference", 0),
        ("/model", 0),
        ("/generation", 0),
        ("/ranking", 0),
    ]
    for (_, message, _, _), expected in zip(got[7:], (PREFERENCE, MODEL, GENERATION)):
        _assert_fields(message, expected)
    ranking = got[10][1]
    for field, want in RANKING.items():  # repeated integers and doubles exactly as given
        value = getattr(ranking, field)
        if isinstance(want, list):
            assert [_bits(v) if isinstance(v, float) else v for v in value] == [
                _bits(w) if isinstance(w, float) else w for w in want
            ], field
        else:
            assert (_bits(value) == _bits(want)) if isinstance(want, float) else value == want, field
    rows = [(full, i, 6) for i in range(4)] + [(cut, i, int(lengths[i])) for i in range(3)]
    for k, ((_, message, _, _), (e, i, t)) in enumerate(zip(got, rows)):
        _assert_fields(
            message,
            {
                "episode": k,
                "generation": 1,
                "role": "child" if k < 4 else "eval",
                "policy_id": int(e["policy_ids"][i]),
                "parent_id": int(e["parent_ids"][i]),
                "reset_seed": int(e["seeds"][i]),
                "steps": t,
                "obs_dim": e["obs"].shape[2],
                "act_dim": 1,
                "observations": e["obs"][i, :t].reshape(-1),
                "actions": e["actions"][i, :t].reshape(-1),
                "rewards": e["rewards"][i, :t],
                "true_return": float(e["returns"][i]),
                "predicted_return": float(e["predicted"][i]),
                "selection_signal": float(e["signal"][i]),
            },
        )
    assert log.counts == {"/episode": 7, "/preference": 1, "/model": 1, "/generation": 1, "/ranking": 1}


def test_schema_records_equal_what_mcap_protobufs_writer_stores(tmp_path):
    messages = {
        "/episode": schema.Episode(episode=1),
        "/preference": schema.Preference(preference=1),
        "/model": schema.ModelRound(round=1),
        "/generation": schema.Generation(generation=1),
        "/ranking": schema.Ranking(preference=1),
    }
    with open(tmp_path / "peer.mcap", "wb") as f:
        peer = ProtobufWriter(f)
        for topic, message in messages.items():
            peer.write_message(topic, message)
        peer.finish()
    log = RunLog(tmp_path / "ours.mcap", {})
    log.episodes(EpisodeRecords(first_index=0, generation=0, role="child", **_episodes(np.random.default_rng(0), n=1)))
    log.preference(preference=1)
    log.model_round(round=1)
    log.generation(generation=1)
    log.ranking(preference=1)
    log.close("complete")

    def records(path):
        with open(path, "rb") as f:
            summary = make_reader(f).get_summary()
        return {
            c.topic: (
                c.message_encoding,
                summary.schemas[c.schema_id].name,
                summary.schemas[c.schema_id].encoding,
                summary.schemas[c.schema_id].data,
            )
            for c in summary.channels.values()
        }

    peer, ours = records(tmp_path / "peer.mcap"), records(tmp_path / "ours.mcap")
    assert set(ours) == set(schema.TOPICS) and ours == peer
    assert ours["/episode"][:3] == ("protobuf", "pbrl.log.Episode", "protobuf")


def test_episode_bytes_equal_protobuf_for_other_lengths_and_zero_doubles(tmp_path):
    """The row-by-row paths (a row of another length, a +0.0 double) beside the all-rows one."""
    rng = np.random.default_rng(2)
    e = _episodes(rng, steps=9)
    e["returns"] = np.array([0.0, -0.0, 3.0, 0.0])
    e["predicted"] = np.array([1.0, 0.0, 2.0, math.nan])
    e["policy_ids"] = e["policy_ids"].astype(np.uint64)  # integer dtypes other than int64
    e["seeds"] = e["seeds"].astype(np.uint32)
    log = RunLog(tmp_path / "a.mcap", {})
    log.episodes(
        EpisodeRecords(first_index=0, generation=2, role="parent", **e, lengths=np.array([9, 9, 9, 9]))
    )  # all full: the all-rows path
    log.episodes(EpisodeRecords(first_index=4, generation=2, role="parent", **e, lengths=np.array([9, 0, 4, 1])))
    log.close("complete")
    with open(tmp_path / "a.mcap", "rb") as f:
        written = [m.data for _, _, m in make_reader(f).iter_messages(topics=["/episode"], log_time_order=False)]
    expected = [
        schema.Episode(
            episode=first + i,
            generation=2,
            role="parent",
            policy_id=int(e["policy_ids"][i]),
            parent_id=int(e["parent_ids"][i]),
            reset_seed=int(e["seeds"][i]),
            steps=t,
            obs_dim=2,
            act_dim=1,
            observations=e["obs"][i, :t].reshape(-1).tolist(),
            actions=e["actions"][i, :t].reshape(-1).tolist(),
            rewards=e["rewards"][i, :t].tolist(),
            true_return=float(e["returns"][i]),
            predicted_return=float(e["predicted"][i]),
            selection_signal=float(e["signal"][i]),
        ).SerializeToString()
        for first, ts in ((0, [9, 9, 9, 9]), (4, [9, 0, 4, 1]))
        for i, t in enumerate(ts)
    ]
    assert written == expected


def _stream(data: bytes) -> list:
    """The records mcap's stream reader reads from a file's first bytes, chunks whole."""
    import io

    out = []
    try:
        for record in StreamReader(io.BytesIO(data), emit_chunks=True).records:
            out.append(record)
    except Exception:  # the end of a file still being written
        pass
    return out


def test_flush_puts_every_message_so_far_on_disk_and_attach_closes_the_chunk_first(tmp_path):
    log = RunLog(tmp_path / "a.mcap", {})
    e = _episodes(np.random.default_rng(3))
    log.episodes(EpisodeRecords(first_index=0, generation=0, role="child", **e))
    log.generation(generation=0)
    log.flush()
    shutil.copy(tmp_path / "a.mcap", tmp_path / "killed.mcap")  # what a kill after the flush leaves
    log.episodes(EpisodeRecords(first_index=4, generation=1, role="child", **e))
    log.attach("pbrl/artifacts/gen000001.safetensors", b"abc")
    kinds = [
        type(r).__name__ for r in _stream((tmp_path / "a.mcap").read_bytes()) if isinstance(r, (Chunk, Attachment))
    ]
    assert kinds == ["Chunk", "Chunk", "Attachment"]  # generation 1's episodes before the attachment
    log.close("complete")
    chunks = [r for r in _stream((tmp_path / "killed.mcap").read_bytes()) if isinstance(r, Chunk)]
    assert len(chunks) == 1
    assert [t for t, *_ in _decoded(tmp_path / "a.mcap")][:5] == ["/episode"] * 4 + ["/generation"]


def test_copy_prefix_keeps_each_messages_bytes_and_log_time(tmp_path):
    write_tiny_log(tmp_path / "src.mcap", generations=3)
    out = RunLog(tmp_path / "out.mcap", {"task": "copy_memory"})
    out.copy_prefix(tmp_path / "src.mcap", before_generation=2)
    out.close("interrupted")

    def messages(path):
        with open(path, "rb") as f:
            return [
                (c.topic, m.sequence, m.log_time, m.data)
                for _, c, m in make_reader(f).iter_messages(log_time_order=False)
            ]

    src, copied = messages(tmp_path / "src.mcap"), messages(tmp_path / "out.mcap")
    assert len(copied) == 10 and copied == src[:10]  # 2 x (4 episodes + 1 generation)
    assert out.counts == {"/episode": 8, "/preference": 0, "/model": 0, "/generation": 2, "/ranking": 0}
