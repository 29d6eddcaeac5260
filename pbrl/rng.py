"""Named random streams derived from the run's one seed.

Each part of the pipeline draws from its own stream, so adding draws in one part never shifts
another's numbers. Streams are `numpy.random.Generator`s (PCG64) keyed by (seed, name).
"""

from __future__ import annotations

import zlib

import numpy as np
import torch

STREAMS = (
    "policy_init",
    "mutation",
    "train_seeds",
    "eval_seeds",
    "query",
    "minibatch",
    "model_init",
    "dropout",
    "teacher",
)


def stream(seed: int, name: str) -> np.random.Generator:
    key = zlib.crc32(name.encode())  # stable across processes, unlike hash()
    return np.random.Generator(np.random.PCG64(np.random.SeedSequence(seed, spawn_key=(key,))))


def streams(seed: int) -> dict[str, np.random.Generator]:
    return {name: stream(seed, name) for name in STREAMS}


def torch_generator(rng: np.random.Generator) -> torch.Generator:
    """A torch generator seeded by one draw of `rng`."""
    return torch.Generator().manual_seed(int(rng.integers(0, 2**63 - 1)))


def reset_seeds(rng: np.random.Generator, n: int) -> np.ndarray:
    """n environment reset seeds (n,) int64 in [0, 2^31)."""
    return rng.integers(0, 2**31, size=n, dtype=np.int64)
