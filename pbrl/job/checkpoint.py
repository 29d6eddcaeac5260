"""Checkpoints: everything a run needs to go on from a generation boundary as if never stopped.

The loop's state (pbrl/loop_state.py's LoopState, as named values: GA population, ids, counters),
every random stream's state, and the selection signal's own state (`ReturnModel.state_dict`: the model, its dropout generator, optimizer and buffer). Written atomically (temporary file, fsync, rename, fsync of the directory), so
a kill or a full disk while writing leaves the previous checkpoint intact.

File format: one header line `pbrl-checkpoint-2 <sha256 of the rest> <sha256 of the comparable
config>`, then the payload as `torch.save` bytes (loaded with weights_only=True: no code runs).
`load` checks the digest before it unpickles anything and the config digest before it compares
keys, so one flipped byte anywhere is an error naming the file, never a silent resume.
"""

from __future__ import annotations

import hashlib
import io
import json
import os
from pathlib import Path

import numpy as np
import torch

from pbrl.config.diff import comparable_config, config_diff

FORMAT = "pbrl-checkpoint-2"  # 2: the signal (ReturnModel / TrueReturn) saves itself; a "teacher" stream  # the payload's format key
MAGIC = b"pbrl-checkpoint-2"  # the file's header: magic, payload digest, config digest
NAME = "checkpoint.pt"


class CheckpointError(RuntimeError):
    """A checkpoint that cannot be used: corrupt, of another format, or of another config."""


def save(path: Path, config: dict, state: dict, rngs: dict[str, np.random.Generator], signal) -> None:
    """state: the loop's state as named numbers and arrays; signal: the run's selection signal
    (pbrl.models.return_model.SelectionSignal: it saves itself)."""
    payload = {
        "format": FORMAT,
        "config": comparable_config(config),
        "state": {k: torch.from_numpy(v.copy()) if isinstance(v, np.ndarray) else v for k, v in state.items()},
        "rng": {name: json.dumps(g.bit_generator.state) for name, g in rngs.items()},
        "signal": signal.state_dict(),
    }
    write_atomic(Path(path), payload)


def write_atomic(path: Path, payload: dict) -> None:
    """Write header + payload to `path`.tmp, fsync it, rename it over `path`, fsync the directory."""
    buffer = io.BytesIO()
    torch.save(payload, buffer)
    body = buffer.getvalue()
    config_digest = hashlib.sha256(payload["config"].encode()).hexdigest()
    header = b"%s %s %s\n" % (MAGIC, hashlib.sha256(body).hexdigest().encode(), config_digest.encode())
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "wb") as f:
        f.write(header)
        f.write(body)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)
    fsync(path.parent)


def fsync(path: Path) -> None:
    """Make a file's data, or a rename in a directory, durable (a no-op where `path` cannot be opened)."""
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        if not Path(path).is_dir():  # some filesystems cannot fsync a directory; a file's error is real
            raise
    finally:
        os.close(fd)


def read_verified(path: Path) -> dict:
    """The payload of a checkpoint file whose digest matches; CheckpointError naming it otherwise."""
    path = Path(path)
    data = path.read_bytes()
    head, sep, body = data.partition(b"\n")
    parts = head.split(b" ")
    if not sep or len(parts) != 3 or parts[0] != MAGIC:
        raise CheckpointError(f"{path}: corrupt checkpoint (no {MAGIC.decode()} header)")
    if hashlib.sha256(body).hexdigest().encode() != parts[1]:
        raise CheckpointError(f"{path}: corrupt checkpoint (its payload does not match its sha256 digest)")
    try:
        payload = torch.load(io.BytesIO(body), weights_only=True)
    except Exception as err:  # torch raises many kinds for a damaged file
        raise CheckpointError(f"{path}: corrupt checkpoint ({type(err).__name__}: {err})") from err
    if not isinstance(payload, dict) or payload.get("format") != FORMAT:
        raise CheckpointError(f"{path}: not a {FORMAT} checkpoint")
    if hashlib.sha256(str(payload.get("config")).encode()).hexdigest().encode() != parts[2]:
        raise CheckpointError(f"{path}: corrupt checkpoint (its config does not match the config digest)")
    return payload


def load(path: Path, config: dict) -> dict:
    """The checkpoint's payload; CheckpointError naming the file if it is unusable for `config`."""
    payload = read_verified(path)
    diff = config_diff(config, json.loads(payload["config"]))
    if diff:
        raise CheckpointError(
            f"{path}: foreign checkpoint, written by another config (differs in {', '.join(diff)}); "
            "use another job directory or the original config"
        )
    return payload


def restore(payload: dict, rngs: dict[str, np.random.Generator], signal) -> dict:
    """Put every stream and the signal back as saved; the loop's state as `save` was given it."""
    for name, g in rngs.items():
        g.bit_generator.state = json.loads(payload["rng"][name])
    signal.load_state_dict(payload["signal"])
    return {k: v.numpy() if isinstance(v, torch.Tensor) else v for k, v in payload["state"].items()}
