import numpy as np
import torch

from pbrl.evolution.policy import PolicySpec, forward, init_population


def test_table1_policy_sizes():
    assert PolicySpec(1, 1, 4, (16, 16)).n_params == 4 * 16 + 16 + 16 * 16 + 16 + 16 + 1 == 369
    assert PolicySpec(2, 1, 8, (32, 64)).n_params == 16 * 32 + 32 + 32 * 64 + 64 + 64 + 1 == 2721
    assert PolicySpec(2, 1, 1, (32, 64)).sizes == (2, 32, 64, 1)


def test_forward_matches_torch_mlp_per_policy():
    spec = PolicySpec(2, 1, 3, (5, 4))
    params = init_population(spec, 6, np.random.default_rng(0))
    x = np.random.default_rng(1).standard_normal((6, 6)).astype(np.float32)
    out = forward(spec, params, x)
    for i in range(6):
        h = torch.from_numpy(x[i])
        for k, (w, b, fi, fo) in enumerate(spec.layout):
            h = h @ torch.from_numpy(params[i, w:b].reshape(fi, fo)) + torch.from_numpy(params[i, b : b + fo])
            if k < len(spec.layout) - 1:
                h = torch.relu(h)
        np.testing.assert_allclose(out[i], h.numpy(), rtol=1e-5, atol=1e-6)


def test_init_bounds_follow_fan_in():
    spec = PolicySpec(1, 1, 4, (16, 16))
    params = init_population(spec, 200, np.random.default_rng(0))
    w, b, fan_in, fan_out = spec.layout[0]
    layer = params[:, w : b + fan_out]
    assert np.abs(layer).max() <= 1 / np.sqrt(fan_in) and np.abs(layer).max() > 0.9 / np.sqrt(fan_in)


def _sequential_float32(spec: PolicySpec, row: np.ndarray, x: np.ndarray) -> np.ndarray:
    """The straightforward MLP, one multiply-add at a time in numpy float32 scalars: each output is
    (((0 + x_0 W_0j) + x_1 W_1j) + ...) + b_j, then ReLU on hidden layers."""
    h = [np.float32(v) for v in x]
    for k, (w, b, fan_in, fan_out) in enumerate(spec.layout):
        out = []
        for j in range(fan_out):
            acc = np.float32(0.0)
            for i in range(fan_in):
                acc = np.float32(acc + np.float32(h[i] * row[w + i * fan_out + j]))
            acc = np.float32(acc + row[b + j])
            out.append(max(acc, np.float32(0.0)) if k < len(spec.layout) - 1 else acc)
        h = out
    return np.array(h, dtype=np.float32)


def test_forward_is_plain_float32_arithmetic_bit_for_bit():
    # The compiled forward pass (every rollout path's) against the hand-written float32 order.
    for spec in (
        PolicySpec(2, 1, 8, (32, 64)),
        PolicySpec(1, 1, 4, (16, 16)),
        PolicySpec(3, 2, 2, (5,)),
        PolicySpec(2, 3, 1, ()),
    ):
        params = init_population(spec, 5, np.random.default_rng(0)) * 3
        x = np.random.default_rng(1).standard_normal((5, spec.sizes[0])).astype(np.float32)
        out = forward(spec, params, x)
        assert out.shape == (5, spec.act_dim) and out.dtype == np.float32
        for i in range(5):
            np.testing.assert_array_equal(out[i], _sequential_float32(spec, params[i], x[i]))
