"""The genetic algorithm of Such et al. (2018) with the elitism of the paper's appendix A.1.

Pure functions over population arrays; randomness comes in as an explicit generator.
One generation: `reproduce` makes children from uniformly drawn parents, children and parents are
each run for one episode, and `select` keeps the best `population` of all of them.
"""

from __future__ import annotations

import numpy as np


def reproduce(
    parents: np.ndarray, n_children: int, sigma: float, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray]:
    """parents (P, D) -> children (C, D) float32 and the index of each child's parent (C,)."""
    idx = rng.integers(0, parents.shape[0], size=n_children)
    noise = rng.standard_normal(size=(n_children, parents.shape[1]), dtype=np.float32)
    return parents[idx] + np.float32(sigma) * noise, idx


def select(signals: np.ndarray, k: int) -> np.ndarray:
    """Indices of the k highest signals (N,), best first. Ties keep the lower index (stable sort)."""
    return np.argsort(-signals, kind="stable")[:k]
