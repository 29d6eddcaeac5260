"""The return model's training data: every answered query so far, with its episodes' features.

What fills it: the teacher (pbrl/feedback/teacher.py), the choice of queries (pbrl/feedback/query.py), how
many are asked (pbrl/feedback/schedule.py), all gathered by pbrl/feedback/gather.py.
"""

from __future__ import annotations

import numpy as np
import torch


class EpisodeBuffer:
    """Answered queries of Q episodes each, with their per-step features and a label row, as growing tensors.

    Storage (capacity, Q, T, C) float32 and labels (capacity, *label_shape) double when full, so
    adding is amortised O(1). Episodes shorter than T (a gymnasium task's early ends) are stored
    zero-padded with their lengths (capacity, Q) int64; `variable` tells whether any is shorter, so
    that fixed-length tasks skip the model's mask. Pairs (PreferenceBuffer) are Q = 2 with a target
    each; rankings and graded pairs (pbrl/models/shaped.py) use other labels.
    """

    def __init__(
        self,
        steps: int,
        channels: int,
        items: int = 2,
        label_shape: tuple[int, ...] = (),
        label_dtype: torch.dtype = torch.float32,
        capacity: int = 256,
    ):
        self._x = torch.empty((capacity, items, steps, channels))
        self._y = torch.empty((capacity, *label_shape), dtype=label_dtype)
        self._len = torch.empty((capacity, items), dtype=torch.int64)
        self.size = 0
        self.variable = False

    @property
    def steps(self) -> int:
        return self._x.shape[2]

    def add_items(self, x: np.ndarray, labels: np.ndarray, lengths: np.ndarray | None = None) -> None:
        """x (n, Q, T, C); labels (n, *label_shape); lengths (n, Q) real steps (None: T)."""
        n, steps = len(labels), self.steps
        while self.size + n > self._x.shape[0]:
            self._x = torch.cat([self._x, torch.empty_like(self._x)])
            self._y = torch.cat([self._y, torch.empty_like(self._y)])
            self._len = torch.cat([self._len, torch.empty_like(self._len)])
        self._x[self.size : self.size + n] = torch.from_numpy(np.asarray(x, dtype=np.float32))
        self._y[self.size : self.size + n] = torch.from_numpy(np.asarray(labels)).to(self._y.dtype)
        lengths = (
            np.full((n, self._x.shape[1]), steps, dtype=np.int64)
            if lengths is None
            else np.asarray(lengths, dtype=np.int64)
        )
        self._len[self.size : self.size + n] = torch.from_numpy(lengths)
        self.variable = self.variable or bool((lengths < steps).any())
        self.size += n

    def sample_with_lengths(
        self, rng: np.random.Generator, batch: int | tuple[int, ...]
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Uniform with replacement: episodes (*batch, Q, T, C), labels (*batch, *label_shape) and
        lengths (*batch, Q); batch (K, B) draws one minibatch per ensemble member (row-major, so
        K = 1 draws what batch B draws)."""
        idx = torch.from_numpy(rng.integers(0, self.size, size=batch))
        return self._x[idx], self._y[idx], self._len[idx]

    def state_dict(self) -> dict:
        return {
            "x": self._x[: self.size].clone(),
            "y": self._y[: self.size].clone(),
            "lengths": self._len[: self.size].clone(),
        }

    def load_state_dict(self, state: dict) -> None:
        self.size = 0
        self.variable = False
        lengths = state.get("lengths")  # absent from checkpoints of fixed-length runs before issue 13
        self.add_items(state["x"].numpy(), state["y"].numpy(), None if lengths is None else lengths.numpy())


class PreferenceBuffer(EpisodeBuffer):
    """Every preference so far: pairs (Q = 2) with the Bradley-Terry target of the first episode."""

    def __init__(self, steps: int, channels: int, capacity: int = 256):
        super().__init__(steps, channels, 2, (), torch.float32, capacity)

    def add(
        self,
        x_a: np.ndarray,
        x_b: np.ndarray,
        targets: np.ndarray,
        len_a: np.ndarray | None = None,
        len_b: np.ndarray | None = None,
    ) -> None:
        """x_a, x_b (n, T, C); targets (n,) in {0, 0.5, 1}; len_a, len_b (n,) real steps (None: T)."""
        n, steps = len(targets), self.steps
        lengths = np.stack(
            [np.full(n, steps, dtype=np.int64) if v is None else np.asarray(v, dtype=np.int64) for v in (len_a, len_b)],
            axis=1,
        )
        self.add_items(np.stack([x_a, x_b], axis=1).reshape(n, 2, *self._x.shape[2:]), targets, lengths)

    def sample(self, rng: np.random.Generator, batch: int | tuple[int, ...]) -> tuple[torch.Tensor, torch.Tensor]:
        """As `sample_with_lengths`, without the lengths: pairs (*batch, 2, T, C) and targets (*batch,)."""
        pairs, targets, _ = self.sample_with_lengths(rng, batch)
        return pairs, targets
