import numpy as np
import torch

from pbrl.policy import PolicySpec, forward, init_population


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


def test_batch_forward_is_forward_bit_for_bit():
    from pbrl.policy import BatchForward

    for spec in (PolicySpec(2, 1, 8, (32, 64)), PolicySpec(1, 1, 4, (16, 16)), PolicySpec(2, 1, 1, (32, 64))):
        params = init_population(spec, 32, np.random.default_rng(0))
        padded = np.random.default_rng(1).standard_normal((32, 20 + spec.history, spec.obs_dim)).astype(np.float32)
        fast = BatchForward(spec, params)
        for t in range(20):
            x = padded[:, t : t + spec.history].reshape(32, -1)
            np.testing.assert_array_equal(fast(x[:, None, :])[:, 0], forward(spec, params, x))
