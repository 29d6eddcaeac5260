"""Checkpoints: everything a run needs to go on from a generation boundary as if never stopped.

GA population and signals, counters, every random stream's state, the model and optimizer, the
preference buffer. Written atomically (temporary file, then rename), so a kill while writing
leaves the previous checkpoint intact.
"""

from __future__ import annotations

import json
import os
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import torch

FORMAT = "pbrl-checkpoint-1"
NAME = "checkpoint.pt"


class CheckpointError(RuntimeError):
    """A checkpoint that cannot be used: corrupt, of another format, or of another config."""


@dataclass
class LoopState:
    """The GA loop's state between generations."""

    generation: int  # the next generation to run
    parents: np.ndarray  # (P, D) float32, best first
    parent_ids: np.ndarray  # (P,) int64
    next_id: int
    episode: int  # episodes logged so far, eval included
    train_episodes: int
    preferences: int
    mean_best8: float


def comparable_config(config: dict) -> str:
    """The config as compared on resume: everything but what cannot change a result."""
    config = json.loads(json.dumps(config))
    config.get("log", {}).pop("progress", None)
    config.pop("checkpoint", None)
    return json.dumps(config, sort_keys=True)


def save(path: Path, config: dict, state: LoopState, rngs: dict[str, np.random.Generator], model, optimizer, buffer) -> None:
    payload = {
        "format": FORMAT,
        "config": comparable_config(config),
        "state": {k: torch.from_numpy(v.copy()) if isinstance(v, np.ndarray) else v for k, v in asdict(state).items()},
        "rng": {name: json.dumps(g.bit_generator.state) for name, g in rngs.items()},
        "model": None if model is None else model.state_dict(),
        "dropout_rng": None if model is None else model.dropout_generator.get_state(),
        "optimizer": None if optimizer is None else optimizer.state_dict(),
        "buffer": None if buffer is None else buffer.state_dict(),
    }
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    torch.save(payload, tmp)
    os.replace(tmp, path)


def load(path: Path, config: dict) -> dict:
    """The checkpoint's payload; CheckpointError naming the file if it is unusable for `config`."""
    try:
        payload = torch.load(path, weights_only=True)
    except Exception as err:  # torch raises many kinds for a damaged file
        raise CheckpointError(f"{path}: corrupt checkpoint ({type(err).__name__}: {err})") from err
    if not isinstance(payload, dict) or payload.get("format") != FORMAT:
        raise CheckpointError(f"{path}: not a {FORMAT} checkpoint")
    diff = config_diff(config, json.loads(payload["config"]))
    if diff:
        raise CheckpointError(
            f"{path}: foreign checkpoint, written by another config (differs in {', '.join(diff)}); "
            "use another job directory or the original config"
        )
    return payload


def config_diff(a: dict, b: dict) -> list[str]:
    """The dotted keys whose values differ between two configs, as compared on resume."""
    fa, fb = _flatten(json.loads(comparable_config(a))), _flatten(json.loads(comparable_config(b)))
    return sorted(k for k in fa.keys() | fb.keys() if fa.get(k) != fb.get(k))


def restore(payload: dict, rngs: dict[str, np.random.Generator], model, optimizer, buffer) -> LoopState:
    for name, g in rngs.items():
        g.bit_generator.state = json.loads(payload["rng"][name])
    if model is not None:
        model.load_state_dict(payload["model"])
        model.dropout_generator.set_state(payload["dropout_rng"])
        optimizer.load_state_dict(payload["optimizer"])
        buffer.load_state_dict(payload["buffer"])
    s = {k: v.numpy() if isinstance(v, torch.Tensor) else v for k, v in payload["state"].items()}
    return LoopState(**s)


def _flatten(d: dict, prefix: str = "") -> dict:
    out = {}
    for k, v in d.items():
        if isinstance(v, dict):
            out.update(_flatten(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = v
    return out
