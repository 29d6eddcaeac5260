"""The preference buffer: every answered preference so far, with both episodes' features.

The teacher is in pbrl/teacher.py, the choice of pairs in pbrl/query.py, how many are asked in
pbrl/schedule.py.
"""

from __future__ import annotations

import numpy as np
import torch


class PreferenceBuffer:
    """Every preference so far, with both episodes' per-step features, as growing tensors.

    Storage (capacity, 2, T, C) float32 doubles when full, so adding is amortised O(1). Episodes
    shorter than T (a gymnasium task's early ends) are stored zero-padded with their lengths
    (capacity, 2) int64; `variable` tells whether any is shorter, so that fixed-length tasks skip
    the model's mask.
    """

    def __init__(self, steps: int, channels: int, capacity: int = 256):
        self._x = torch.empty((capacity, 2, steps, channels))
        self._y = torch.empty(capacity)
        self._len = torch.empty((capacity, 2), dtype=torch.int64)
        self.size = 0
        self.variable = False

    def add(self, x_a: np.ndarray, x_b: np.ndarray, targets: np.ndarray,
            len_a: np.ndarray | None = None, len_b: np.ndarray | None = None) -> None:  # fmt: skip
        """x_a, x_b (n, T, C); targets (n,) in {0, 0.5, 1}; len_a, len_b (n,) real steps (None: T)."""
        n, steps = len(targets), self._x.shape[2]
        while self.size + n > self._x.shape[0]:
            self._x = torch.cat([self._x, torch.empty_like(self._x)])
            self._y = torch.cat([self._y, torch.empty_like(self._y)])
            self._len = torch.cat([self._len, torch.empty_like(self._len)])
        self._x[self.size : self.size + n, 0] = torch.from_numpy(x_a)
        self._x[self.size : self.size + n, 1] = torch.from_numpy(x_b)
        self._y[self.size : self.size + n] = torch.from_numpy(targets)
        for side, lengths in ((0, len_a), (1, len_b)):
            lengths = np.full(n, steps, dtype=np.int64) if lengths is None else np.asarray(lengths, dtype=np.int64)
            self._len[self.size : self.size + n, side] = torch.from_numpy(lengths)
            self.variable = self.variable or bool((lengths < steps).any())
        self.size += n

    def sample(self, rng: np.random.Generator, batch: int | tuple[int, ...]) -> tuple[torch.Tensor, torch.Tensor]:
        """Uniform with replacement: pairs (*batch, 2, T, C) and targets (*batch,); batch (K, B) draws
        one minibatch per ensemble member (row-major, so K = 1 draws what batch B draws)."""
        pairs, targets, _ = self.sample_with_lengths(rng, batch)
        return pairs, targets

    def sample_with_lengths(self, rng: np.random.Generator, batch: int | tuple[int, ...]) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """As `sample` (the same draws), with the episodes' lengths (*batch, 2)."""
        idx = torch.from_numpy(rng.integers(0, self.size, size=batch))
        return self._x[idx], self._y[idx], self._len[idx]

    def state_dict(self) -> dict:
        return {"x": self._x[: self.size].clone(), "y": self._y[: self.size].clone(), "lengths": self._len[: self.size].clone()}

    def load_state_dict(self, state: dict) -> None:
        self.size = 0
        self.variable = False
        lengths = state.get("lengths")  # absent from checkpoints of fixed-length runs before issue 13
        len_a, len_b = (None, None) if lengths is None else (lengths[:, 0].numpy(), lengths[:, 1].numpy())
        self.add(state["x"][:, 0].numpy(), state["x"][:, 1].numpy(), state["y"].numpy(), len_a, len_b)
