"""Memory policies: an MLP over the last H observations, one flat parameter row per policy.

A population is a float32 array (P, D). `forward` runs all P policies at once on their own inputs;
the layers are views into that array, so the GA works on plain rows and never on modules.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np


@dataclass(frozen=True)
class PolicySpec:
    obs_dim: int
    act_dim: int
    history: int
    hidden: tuple[int, ...]

    @property
    def sizes(self) -> tuple[int, ...]:
        return (self.obs_dim * self.history, *self.hidden, self.act_dim)

    @cached_property
    def layout(self) -> tuple[tuple[int, int, int, int], ...]:
        """(weight offset, bias offset, fan_in, fan_out) per layer in a flat parameter row."""
        out, offset = [], 0
        for fan_in, fan_out in zip(self.sizes[:-1], self.sizes[1:]):
            out.append((offset, offset + fan_in * fan_out, fan_in, fan_out))
            offset += fan_in * fan_out + fan_out
        return tuple(out)

    @property
    def n_params(self) -> int:
        w, b, _, fan_out = self.layout[-1]
        return b + fan_out


def init_population(spec: PolicySpec, n: int, rng: np.random.Generator) -> np.ndarray:
    """(n, D) float32. PyTorch's nn.Linear default: weights and biases ~ U(-1/sqrt(fan_in), 1/sqrt(fan_in))."""
    params = np.empty((n, spec.n_params), dtype=np.float32)
    for w, b, fan_in, fan_out in spec.layout:
        bound = 1.0 / np.sqrt(fan_in)
        params[:, w : b + fan_out] = rng.uniform(-bound, bound, size=(n, b + fan_out - w))
    return params


def forward(spec: PolicySpec, params: np.ndarray, x: np.ndarray) -> np.ndarray:
    """params (P, D), x (P, obs_dim * H) -> actions (P, act_dim); ReLU hidden layers, linear output.

    One call; the rollout keeps a `BatchForward` for the whole episode instead."""
    return BatchForward(spec, params)(x[:, None, :])[:, 0].copy()


class BatchForward:
    """The policies' forward pass for one population, with the layer views and outputs set up once.

    One batched ``np.matmul`` per layer on views into the parameter rows, the bias added, ReLU;
    the biases are contiguous copies (an add over a strided view costs twice as much). Call it
    with x (P, 1, obs_dim * H) (a view is fine); it returns its own (P, 1, act_dim) output buffer,
    overwritten by the next call. `params` must not change while it is in use.
    """

    def __init__(self, spec: PolicySpec, params: np.ndarray):
        n, dtype = params.shape[0], np.result_type(params.dtype, np.float32)
        self.layers = [
            (params[:, w:b].reshape(-1, fan_in, fan_out), params[:, None, b : b + fan_out].copy(), np.empty((n, 1, fan_out), dtype=dtype))
            for w, b, fan_in, fan_out in spec.layout
        ]  # fmt: skip
        self._zero = dtype.type(0)

    def __call__(self, x: np.ndarray) -> np.ndarray:
        h = x
        last = len(self.layers) - 1
        for i, (weight, bias, out) in enumerate(self.layers):
            np.matmul(h, weight, out=out)
            np.add(out, bias, out=out)
            if i < last:
                np.maximum(out, self._zero, out=out)
            h = out
        return h
