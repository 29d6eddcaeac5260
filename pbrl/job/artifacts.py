"""What a run learned, kept in its own log: the kept population, the best policy, the return model.

At each checkpoint and at the end, the run adds one MCAP attachment to `log.mcap`, named
``pbrl/artifacts/gen<G>.safetensors`` (G = the last completed generation, six digits) with media
type `application/x-safetensors`. Its bytes are a safetensors file (an 8-byte header length, a JSON
header of names, dtypes, shapes and offsets, then the raw little-endian arrays), so it loads without
executing code (no pickle) and any safetensors reader opens it:

    population    (P, D) float32  the kept population after generation G, highest signal first
    policy_ids    (P,)   int64    their ids (`/episode.policy_id`)
    signals       (P,)   float64  their selection signals (predicted or true return)
    best_policy   (D,)   float32  row 0 of `population`: the policy with the highest signal
    model.<key>          float32  the return model's state dict (`pbrl.models.tcn.TCN` parameter names;
                                  an ensemble of K members is one TCN with `members=K`), model conditions only

The safetensors metadata (strings) says what to rebuild them with: `format`, `generation`,
`final` (`true` for the end of the run), `task`, `condition`, `env_id`, `steps`, `policy_spec`
(JSON of PolicySpec), `tcn_spec` (JSON of TCNSpec, empty without a model), `model_input` (what the
model reads, `pbrl.models.model_input`; absent before schema version 3: obs_action), `ensemble` (members),
`best_policy_id`.

An attachment is written outside the chunks after closing the chunk in progress, and the file is
flushed, so a killed run's log keeps the last checkpoint's attachment: `load` streams the file
and stops quietly at the cut.
"""

from __future__ import annotations

import json
import struct
from collections.abc import Iterator
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
from mcap.exceptions import McapError
from mcap.records import Attachment, Footer
from mcap.stream_reader import StreamReader

from pbrl.evolution.policy import BatchForward, PolicySpec

FORMAT = "pbrl-artifacts/1"
PREFIX = "pbrl/artifacts/"
MEDIA_TYPE = "application/x-safetensors"


class ArtifactError(LookupError):
    """A log without (readable) artifacts, or without the policy / model asked for; names the file."""


def attachment_name(generation: int) -> str:
    return f"{PREFIX}gen{generation:06d}.safetensors"


def generation_of(name: str) -> int:
    return int(name[len(PREFIX) + 3 : -len(".safetensors")])


def encode(
    generation: int,
    final: bool,
    population: np.ndarray,
    policy_ids: np.ndarray,
    signals: np.ndarray,
    info: dict[str, str],
    model_state: dict[str, np.ndarray] | None = None,
) -> bytes:
    """The safetensors bytes of one checkpoint's artifacts. population (P, D), policy_ids (P,),
    signals (P,) sorted by signal, highest first; model_state: name -> array (float32)."""
    tensors = {
        "population": np.ascontiguousarray(population, dtype=np.float32),
        "policy_ids": np.ascontiguousarray(policy_ids, dtype=np.int64),
        "signals": np.ascontiguousarray(signals, dtype=np.float64),
        "best_policy": np.ascontiguousarray(population[0], dtype=np.float32),
    }
    for key, value in (model_state or {}).items():
        tensors[f"model.{key}"] = np.ascontiguousarray(value, dtype=np.float32)
    meta = {
        **info,
        "format": FORMAT,
        "generation": str(generation),
        "final": "true" if final else "false",
        "best_policy_id": str(int(policy_ids[0])),
    }
    return _safetensors(tensors, meta)


_DTYPES = {np.dtype("<f4"): "F32", np.dtype("<f8"): "F64", np.dtype("<i8"): "I64"}
_NUMPY = {v: k for k, v in _DTYPES.items()}


def _safetensors(tensors: dict[str, np.ndarray], meta: dict[str, str]) -> bytes:
    """The safetensors layout: JSON header with sorted keys, padded with spaces to 8 bytes, then
    the arrays in name order, contiguous.

    Written here, not with the `safetensors` package, because the same run must give the same log
    bytes: the package (0.8.0) serializes its metadata map, a Rust HashMap, in each process's
    random order, so the same tensors give other bytes in another process
    (tests/test_safetensors_bytes.py checks both). Any safetensors reader opens these bytes."""
    header: dict[str, object] = {"__metadata__": dict(sorted(meta.items()))}
    offset, blobs = 0, []
    for name in sorted(tensors):
        a = np.ascontiguousarray(tensors[name])
        a = a.astype(a.dtype.newbyteorder("<"), copy=False)
        data = a.tobytes()
        header[name] = {"dtype": _DTYPES[a.dtype], "shape": list(a.shape), "data_offsets": [offset, offset + len(data)]}
        offset += len(data)
        blobs.append(data)
    text = json.dumps(header, sort_keys=True, separators=(",", ":")).encode()
    text += b" " * (-len(text) % 8)
    return struct.pack("<Q", len(text)) + text + b"".join(blobs)


def _read_safetensors(data: bytes) -> tuple[dict[str, np.ndarray], dict[str, str]]:
    (n,) = struct.unpack("<Q", data[:8])
    header = json.loads(data[8 : 8 + n])
    meta = header.pop("__metadata__", {})
    base = 8 + n
    out = {}
    for name, h in header.items():
        begin, end = h["data_offsets"]
        out[name] = (
            np.frombuffer(
                data, dtype=_NUMPY[h["dtype"]], count=(end - begin) // _NUMPY[h["dtype"]].itemsize, offset=base + begin
            )
            .reshape(h["shape"])
            .copy()
        )
    return out, meta


@dataclass
class Artifacts:
    """One checkpoint's artifacts, decoded."""

    generation: int
    final: bool
    meta: dict[str, str]
    population: np.ndarray  # (P, D) float32
    policy_ids: np.ndarray  # (P,) int64
    signals: np.ndarray  # (P,) float64
    model_state: dict[str, np.ndarray] = field(default_factory=dict)  # without the `model.` prefix

    @property
    def policy_spec(self) -> PolicySpec:
        d = json.loads(self.meta["policy_spec"])
        return PolicySpec(d["obs_dim"], d["act_dim"], d["history"], tuple(d["hidden"]))


def decode(data: bytes) -> Artifacts:
    t, meta = _read_safetensors(data)
    if meta.get("format") != FORMAT:
        raise ArtifactError(f"artifacts of format {meta.get('format')!r}; this pbrl reads {FORMAT!r}")
    model = {k[len("model.") :]: v for k, v in t.items() if k.startswith("model.")}
    return Artifacts(
        int(meta["generation"]), meta["final"] == "true", meta, t["population"], t["policy_ids"], t["signals"], model
    )


def iter_attachments(path: Path) -> Iterator[tuple[str, bytes]]:
    """(name, data) of every pbrl artifacts attachment, in file order; a truncated log yields those
    before the cut. Chunks are skipped undecompressed, so this costs little more than reading the file."""
    with open(path, "rb") as f:
        records = StreamReader(f, emit_chunks=True, record_size_limit=1 << 31).records
        while True:
            try:
                record = next(records)
            except StopIteration:
                return
            except (McapError, EOFError, ValueError, OSError, KeyError, struct.error):
                return  # the cut of a killed run
            if isinstance(record, Attachment) and record.name.startswith(PREFIX):
                yield record.name, bytes(record.data)
            elif isinstance(record, Footer):
                return


def copy_before(source: Path, log, before_generation: int) -> None:
    """Attach to a RunLog the artifacts of `source`'s checkpoints before `before_generation` (a resume,
    after `RunLog.copy_prefix` copied its messages)."""
    for name, data in iter_attachments(source):
        if generation_of(name) < before_generation:
            log.attach(name, data)


def load(path: Path, generation: int | None = None) -> Artifacts:
    """The artifacts of the last checkpoint (the end of the run, for a complete log), or of `generation`."""
    path = Path(path)
    if not path.is_file():
        raise ArtifactError(f"{path}: no such log")
    found = {}
    for name, data in iter_attachments(path):
        found[name] = data
    if not found:
        raise ArtifactError(
            f"{path}: no saved artifacts (a log from before they were kept, or killed before its first checkpoint)"
        )
    if generation is None:
        name = max(found)  # zero-padded: the last generation
    else:
        name = attachment_name(generation)
        if name not in found:
            have = ", ".join(str(generation_of(n)) for n in sorted(found))
            raise ArtifactError(f"{path}: no artifacts of generation {generation}; saved: {have}")
    try:
        return decode(found[name])
    except ArtifactError as err:
        raise ArtifactError(f"{path}: {err}") from err
    except Exception as err:
        raise ArtifactError(f"{path}: unreadable artifacts {name} ({type(err).__name__}: {err})") from err


def generations(path: Path) -> list[int]:
    """The generations whose artifacts the log holds."""
    return sorted(generation_of(n) for n, _ in iter_attachments(Path(path)))


@dataclass
class Policy:
    """A saved policy as a callable: history windows (N, H * obs_dim) -> actions (N, act_dim) (the MLP's
    output; the environment clips it to the action space, as the rollout does)."""

    spec: PolicySpec
    params: np.ndarray  # (D,) float32
    policy_id: int
    generation: int
    task: str
    env_id: str
    steps: int

    def __call__(self, windows: np.ndarray) -> np.ndarray:
        x = np.asarray(windows, dtype=np.float32)
        single = x.ndim == 1
        x = x.reshape(-1, 1, self.spec.obs_dim * self.spec.history)
        out = BatchForward(self.spec, np.repeat(self.params[None], x.shape[0], axis=0))(x)[:, 0].copy()
        return out[0] if single else out

    task_config: str = ""  # JSON of the run's TaskConfig

    def make_env(self, n: int):
        """A vector env of n sub-envs of the run's task, as the run made it."""
        import gymnasium as gym

        if self.task_config:
            from pbrl.config import ModelSpecConfig, TaskConfig
            from pbrl.tasks.registry import make_vec

            d = json.loads(self.task_config)
            for key in ("return_model", "reward_model"):
                if isinstance(d.get(key), dict):
                    d[key] = ModelSpecConfig(**d[key])
            return make_vec(TaskConfig(**d), n)
        return gym.make_vec(self.env_id, num_envs=n, vectorization_mode="vector_entry_point")

    def play(self, seeds) -> Episodes:  # noqa: F821
        """One episode per reset seed (N,), all in one batched rollout; returns pbrl.evolution.rollout.Episodes."""
        from pbrl.evolution.rollout import rollout

        seeds = np.asarray(seeds, dtype=np.int64)
        env = self.make_env(len(seeds))
        try:
            return rollout(env, self.spec, np.repeat(self.params[None], len(seeds), axis=0), seeds, self.steps)
        finally:
            env.close()


def policy_from(art: Artifacts, policy: str | int = "best") -> Policy:
    if policy == "best":
        row = 0
    else:
        rows = np.flatnonzero(art.policy_ids == int(policy))
        if rows.size == 0:
            raise ArtifactError(
                f"no policy {policy} in the kept population of generation {art.generation}; ids: {', '.join(map(str, art.policy_ids))}"
            )
        row = int(rows[0])
    m = art.meta
    return Policy(
        art.policy_spec,
        art.population[row].copy(),
        int(art.policy_ids[row]),
        art.generation,
        m["task"],
        m["env_id"],
        int(m["steps"]),
        m.get("task_config", ""),
    )


def load_policy(log: str | Path, policy: str | int = "best", generation: int | None = None) -> Policy:
    """The kept policy `policy` ("best" = highest selection signal, or a policy id) of the log's last
    checkpoint (or of `generation`), as a callable."""
    return policy_from(load(Path(log), generation), policy)


def model_from(art: Artifacts):
    """The return model as a `pbrl.models.tcn.TCN` in eval mode (an ensemble of K members is one
    TCN with `members=K`, as the run trained it)."""
    import torch

    from pbrl.models.tcn import TCN, TCNSpec

    if not art.meta.get("tcn_spec"):
        raise ArtifactError(f"condition {art.meta.get('condition')!r} has no return model")
    net = TCN(
        TCNSpec(**json.loads(art.meta["tcn_spec"])),
        init=art.meta.get("model_init") or "normal_0.01",
        members=int(art.meta.get("ensemble") or 1),
    )
    net.load_state_dict({key: torch.from_numpy(v.copy()) for key, v in art.model_state.items()})
    net.eval()
    return net


def model_input_of(art: Artifacts) -> str:
    """What the artifact's model reads (`pbrl.models.model_input`); artifacts before schema version 3 read obs_action."""
    from pbrl.models import model_input

    return art.meta.get("model_input") or model_input.LEGACY


def load_model(log: str | Path, generation: int | None = None):
    """The log's return model (last checkpoint, or `generation`) as a TCN in eval mode."""
    return model_from(load(Path(log), generation))


def predict_returns(model, features: np.ndarray, lengths: np.ndarray | None = None) -> np.ndarray:
    """features (N, T', obs_dim + act_dim) (`pbrl.models.model_input`, the artifact's `model_input_of`), their
    lengths (N,) or None -> (N,) float64 predicted returns: the members' mean, computed as the run's
    selection computes it."""
    import torch

    x = torch.from_numpy(np.ascontiguousarray(features, dtype=np.float32))
    full = lengths is None or bool(
        (np.asarray(lengths) == x.shape[1]).all()
    )  # as the run's selection: no mask for full lengths
    lens = None if full else torch.from_numpy(np.asarray(lengths, dtype=np.int64))
    with torch.no_grad():
        members = model.predict_member_returns(x.expand(model.members, *x.shape), lens).double().numpy()
    return members[0] if model.members == 1 else members.mean(axis=0)


def save(
    log,
    generation: int,
    final: bool,
    population: np.ndarray,
    policy_ids: np.ndarray,
    signals: np.ndarray,
    cfg,
    spec: PolicySpec,
    task,
    signal,
) -> None:
    """Attach one checkpoint's artifacts to a RunLog. cfg: RunConfig; task: pbrl.tasks.registry.TaskEnv;
    signal: the run's ReturnModel or TrueReturn (its `.net` is the TCN, None without a model)."""
    net = getattr(signal, "net", None)
    state = None if net is None else {k: v.detach().cpu().numpy() for k, v in net.state_dict().items()}
    info = {
        "task": cfg.task.name,
        "condition": cfg.condition.name,
        "env_id": task.env_id,
        "steps": str(task.steps),
        "task_config": json.dumps(asdict(cfg.task), sort_keys=True),
        "policy_spec": json.dumps({**asdict(spec), "hidden": list(spec.hidden)}),
        "tcn_spec": json.dumps(asdict(net.spec)) if net is not None else "",
        "model_init": cfg.model.init if net is not None else "",
        "model_input": cfg.model.input if net is not None else "",
        "ensemble": str(net.members) if net is not None else "0",
    }
    log.attach(
        attachment_name(generation), encode(generation, final, population, policy_ids, signals, info, state), MEDIA_TYPE
    )
