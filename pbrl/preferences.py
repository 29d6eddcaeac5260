"""Synthetic teacher, preference buffer and the early-stopping query schedule.

Teacher: prefers the episode with the higher true return; equal returns are a tie.
Schedule (the paper gives no formula; README "Query schedule"): each generation asks for
preferences between uniformly drawn pairs of that generation's training episodes, one at a time.
Before a preference joins the buffer it tests the model, which has not seen it: the schedule
stops asking once the model has predicted `patience` fresh preferences in a row correctly
(it has reached the accuracy it can have on the current behaviour), or after
`max_per_generation`. A model that is always right costs `patience` preferences per generation;
every mistake costs more.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from pbrl.models.bradley_terry import LABELS, correct


def teacher_labels(return_a: np.ndarray, return_b: np.ndarray) -> list[str]:
    """(n,), (n,) true returns -> 'first' | 'second' | 'tie' each."""
    return [("first", "tie", "second")[1 - int(s)] for s in np.sign(return_a - return_b)]


@dataclass
class QueryRound:
    """The preferences one generation asked for (n each) and why asking stopped."""

    a: np.ndarray  # (n,) indices into the generation's training episodes
    b: np.ndarray
    labels: list[str]
    prob_first: np.ndarray  # (n,) the model's P(a > b) when asked
    correct: np.ndarray  # (n,) 1, 0, 0.5 (p = 0.5) or NaN (tie)
    decision: str  # 'patience' or 'max_per_generation'
    streak: int

    @property
    def targets(self) -> np.ndarray:
        return np.array([LABELS[label] for label in self.labels], dtype=np.float32)


def ask(
    rng: np.random.Generator,
    predicted: np.ndarray,
    true_returns: np.ndarray,
    patience: int,
    max_queries: int,
) -> QueryRound:
    """Ask for preferences between distinct uniform pairs of the N episodes (predicted, true (N,))."""
    n = predicted.shape[0]
    a, b, labels, probs, hits = [], [], [], [], []
    streak = 0
    while streak < patience and len(a) < max_queries:
        i = int(rng.integers(n))
        j = int(rng.integers(n - 1))
        j += j >= i  # uniform over the other n - 1 episodes
        label = teacher_labels(true_returns[i : i + 1], true_returns[j : j + 1])[0]
        p = 1.0 / (1.0 + np.exp(predicted[j] - predicted[i]))  # equation (2) on predicted returns
        hit = float(correct(np.array([p]), np.array([LABELS[label]]))[0])
        streak = streak + 1 if hit == 1.0 else 0  # a tie or a miss starts the count again
        a.append(i), b.append(j), labels.append(label), probs.append(p), hits.append(hit)
    decision = "patience" if streak >= patience else "max_per_generation"
    return QueryRound(np.array(a), np.array(b), labels, np.array(probs), np.array(hits), decision, streak)


class PreferenceBuffer:
    """Every preference so far, with both episodes' per-step features, as growing tensors.

    Storage (capacity, 2, T, C) float32 doubles when full, so adding is amortised O(1).
    """

    def __init__(self, steps: int, channels: int, capacity: int = 256):
        self._x = torch.empty((capacity, 2, steps, channels))
        self._y = torch.empty(capacity)
        self.size = 0

    def add(self, x_a: np.ndarray, x_b: np.ndarray, targets: np.ndarray) -> None:
        """x_a, x_b (n, T, C); targets (n,) in {0, 0.5, 1}."""
        n = len(targets)
        while self.size + n > self._x.shape[0]:
            self._x = torch.cat([self._x, torch.empty_like(self._x)])
            self._y = torch.cat([self._y, torch.empty_like(self._y)])
        self._x[self.size : self.size + n, 0] = torch.from_numpy(x_a)
        self._x[self.size : self.size + n, 1] = torch.from_numpy(x_b)
        self._y[self.size : self.size + n] = torch.from_numpy(targets)
        self.size += n

    def sample(self, rng: np.random.Generator, batch: int) -> tuple[torch.Tensor, torch.Tensor]:
        """Uniform with replacement: pairs (batch, 2, T, C) and targets (batch,)."""
        idx = torch.from_numpy(rng.integers(0, self.size, size=batch))
        return self._x[idx], self._y[idx]

    def state_dict(self) -> dict:
        return {"x": self._x[: self.size].clone(), "y": self._y[: self.size].clone()}

    def load_state_dict(self, state: dict) -> None:
        self.size = 0
        self.add(state["x"][:, 0].numpy(), state["x"][:, 1].numpy(), state["y"].numpy())
