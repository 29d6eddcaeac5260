import pytest
import torch

from pbrl.models.tcn import TCN, TCNSpec, parameter_count

# Table 1: (in = obs dim + act dim, channels, levels L, kernel K) -> (parameters, Table 1's
# receptive field (K-1)(2^L-1)+1, the field of two convolutions per level 2(K-1)(2^L-1)+1)
TABLE1 = [
    ("copy_memory return", TCNSpec(2, 4, 2, 7), 441, 19, 37),
    ("copy_memory reward", TCNSpec(2, 10, 2, 1), 441, 1, 1),
    ("pendulum_xy return", TCNSpec(3, 12, 3, 7), 5497, 43, 85),
    ("pendulum_xy reward", TCNSpec(3, 32, 3, 1), 5761, 1, 1),
]


@pytest.mark.parametrize("name,spec,params,table1_field,field", TABLE1, ids=[t[0] for t in TABLE1])
def test_table1_parameter_counts_and_receptive_field(name, spec, params, table1_field, field):
    assert parameter_count(TCN(spec)) == params
    assert spec.receptive_field_table1 == table1_field
    assert spec.receptive_field == field


def test_copy_memory_count_by_hand():
    # level 0: conv1 2*4*7 + 4 bias + 4 gain, conv2 4*4*7 + 4 + 4, 1x1 residual 2*4 + 4;
    # level 1: two convs 4*4*7 + 4 + 4; head 4 + 1.
    assert parameter_count(TCN(TCNSpec(2, 4, 2, 7))) == (64 + 120 + 12) + (120 + 120) + 5


@pytest.mark.parametrize("spec", [TABLE1[0][1], TABLE1[2][1]])
def test_causal_with_the_stated_receptive_field(spec):
    # Output t must not depend on inputs after t, and must depend on input t - (field - 1).
    torch.manual_seed(0)
    net = TCN(spec, generator=torch.Generator().manual_seed(1))
    T = spec.receptive_field + 5
    x = torch.randn(1, T, spec.in_channels, requires_grad=True)
    t = T - 3
    net(x)[0, t].backward()
    grad = x.grad[0].abs().sum(dim=1)
    assert torch.all(grad[t + 1 :] == 0)
    assert grad[t - (spec.receptive_field - 1)] > 0
    assert torch.all(grad[: t - (spec.receptive_field - 1)] == 0)


def test_kernel_one_is_a_reward_model():
    # With K = 1 each step's output depends on that step alone: permuting steps permutes outputs.
    spec = TCNSpec(2, 10, 2, 1)
    net = TCN(spec, generator=torch.Generator().manual_seed(0))
    x = torch.randn(3, 7, 2)
    perm = torch.randperm(7, generator=torch.Generator().manual_seed(2))
    assert torch.allclose(net(x)[:, perm], net(x[:, perm]), atol=1e-6)
    assert torch.allclose(net.predict_returns(x), net.predict_returns(x[:, perm]), atol=1e-5)


def test_return_is_sum_of_step_outputs_and_init_is_seeded():
    spec = TCNSpec(3, 12, 3, 7)
    a, b = TCN(spec, torch.Generator().manual_seed(5)), TCN(spec, torch.Generator().manual_seed(5))
    x = torch.randn(4, 200, 3)
    assert torch.equal(a.predict_returns(x), b.predict_returns(x))
    assert torch.allclose(a.predict_returns(x), a(x).sum(1))
