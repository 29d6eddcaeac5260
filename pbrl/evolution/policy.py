"""Memory policies: an MLP over the last H observations, one flat parameter row per policy.

A population is a float32 array (P, D). `forward` runs all P policies at once on their own inputs,
reading the layers straight from the rows, so the GA works on plain rows and never on modules.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numba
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
    """params (P, D), x (P, obs_dim * H) -> actions (P, act_dim); ReLU hidden layers, linear output."""
    return BatchForward(spec, params)(x[:, None, :])[:, 0].copy()


class BatchForward:
    """The policies' forward pass for one population, set up once; `params` must not change while
    it is in use.

    Call it with x (P, 1, obs_dim * H) (a view is fine): it returns its own (P, 1, act_dim) output
    buffer, overwritten by the next call. Whole-episode kernels (`pbrl.evolution.whole_episodes`) call
    `forward_row` with its parts directly: `params` (P, D) float32, `layout` (`layout_array`) and
    the hidden-activation scratch `hidden` (2, widest hidden layer) float32.
    """

    def __init__(self, spec: PolicySpec, params: np.ndarray):
        self.spec = spec
        self.params = np.ascontiguousarray(params, dtype=np.float32)
        self.layout = layout_array(spec)
        self.hidden = np.empty((2, max(spec.sizes[1:-1], default=1)), dtype=np.float32)
        self.out = np.empty((params.shape[0], 1, spec.act_dim), dtype=np.float32)

    def __call__(self, x: np.ndarray) -> np.ndarray:
        _forward_rows(
            self.params, self.layout, np.ascontiguousarray(x[:, 0], dtype=np.float32), self.hidden, self.out[:, 0]
        )
        return self.out


def layout_array(spec: PolicySpec) -> np.ndarray:
    """spec.layout as an (L, 4) uint64 array (weight offset, bias offset, fan_in, fan_out per
    layer); unsigned, so that the compiled loops index without negative-index checks and vectorise
    (measured: twice as fast as with int64)."""
    return np.array(spec.layout, dtype=np.uint64)


# The one forward pass, compiled (numba): the rollouts of every task, the gymnasium step loop
# (through BatchForward) and the envs' whole-episode kernels all call `forward_row`, so a policy
# acts the same on every path. Each output is (sum_i x_i W_ij) + b_j in float32, summed over i in
# order from 0 (numba does not contract to FMA unless asked): plain float32 arithmetic that a
# reader can redo by hand (tests/test_policy.py). The loop runs over W row by row (an axpy over j
# that the compiler vectorises), and a whole-episode kernel runs one policy's episode at a time,
# so its weights (11 KB for Pendulum-xy) stay in L1 cache for all of it.
@numba.njit(cache=True, nogil=True, boundscheck=False)
def forward_row(row, layout, x, hidden, out):  # pragma: no cover - compiled
    """One policy: row (D,) float32 parameters, x (fan_in,) float32 -> out (act_dim,) float32;
    hidden (2, width) float32 scratch."""
    n_layers = layout.shape[0]
    src = x
    for layer in range(n_layers):
        w, b, fan_in, fan_out = layout[layer, 0], layout[layer, 1], layout[layer, 2], layout[layer, 3]
        last = layer == n_layers - 1
        dst = out if last else hidden[layer % 2]
        for j in range(fan_out):
            dst[j] = 0.0
        for i in range(fan_in):
            xi = src[i]
            base = w + i * fan_out
            for j in range(fan_out):
                dst[j] += xi * row[base + j]
        for j in range(fan_out):
            v = dst[j] + row[b + j]
            if not last and v < 0.0:  # ReLU; NaN passes through, as np.maximum
                v = np.float32(0.0)
            dst[j] = v
        src = dst[:fan_out]


@numba.njit(cache=True, nogil=True, boundscheck=False)
def _forward_rows(params, layout, x, hidden, out):  # pragma: no cover - compiled
    """P policies: params (P, D), x (P, fan_in) -> out (P, act_dim), all float32."""
    for p in range(params.shape[0]):
        forward_row(params[p], layout, x[p], hidden, out[p])
