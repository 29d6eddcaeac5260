"""The TCN's hand-written forward and backward (`_ConvStack`) against the straightforward TCN.

The reference is `pbrl.models.tcn_reference`, run in float64: Bai et al.'s block written the
plain way, member by member (weight norm by its formula g * v / ||v||, each causal convolution as
F.pad on the left + F.conv1d, ReLU, dropout factors, the residual with a 1x1 conv where widths
differ, the linear head, the sum over each episode's steps); its gradients come from autograd. The fast path must agree within float32 rounding, outputs and
the gradients of every parameter and of the input, for Table 1's four sizes, one member and
three, with and without variable lengths, with either grouping of the products (`_Taps`,
`_Im2col`) forced.
"""

from __future__ import annotations

import pytest
import torch

from pbrl.models import tcn, tcn_reference
from pbrl.models.tcn import TCN, TCNSpec, masked_sum

SIZES = [  # (task model, spec, T)
    ("copy_memory return", TCNSpec(2, 4, 2, 7), 7),
    ("copy_memory reward", TCNSpec(2, 10, 2, 1), 7),
    ("pendulum_xy return", TCNSpec(3, 12, 3, 7), 200),
    ("pendulum_xy reward", TCNSpec(3, 32, 3, 1), 200),
]


def _check(net: TCN, x: torch.Tensor, lengths: torch.Tensor | None, scales: list[torch.Tensor] | None) -> None:
    g = torch.Generator().manual_seed(11)
    coef = torch.randn(x.shape[:2], generator=g, dtype=torch.float64)  # a random linear functional of the returns
    x32 = x.float().requires_grad_()
    fast = net.forward_members(x32)
    (masked_sum(fast, lengths).double() * coef).sum().backward()

    params = {name: p.detach().double().requires_grad_() for name, p in net.state_dict().items()}
    x64 = x.clone().requires_grad_()
    ref = tcn_reference.forward(params, x64, None if scales is None else [s.double() for s in scales])
    (tcn_reference.predicted_returns(ref, lengths) * coef).sum().backward()

    torch.testing.assert_close(
        fast.detach().double(), ref.detach(), rtol=1e-5, atol=1e-6 * float(ref.detach().abs().max())
    )
    grads = dict(net.named_parameters())
    assert grads.keys() == params.keys()
    for name, p in params.items():
        scale = float(p.grad.abs().max())
        torch.testing.assert_close(grads[name].grad.double(), p.grad, rtol=1e-4, atol=1e-5 * scale, msg=name)
    torch.testing.assert_close(x32.grad.double(), x64.grad, rtol=1e-4, atol=1e-5 * float(x64.grad.abs().max()))
    if lengths is not None:
        steps = torch.arange(x.shape[2])
        assert (x32.grad[:, steps[None, :] >= lengths[:, None]] == 0).all()  # padded steps: no gradient


@pytest.fixture(params=["taps", "im2col"])
def grouping(request, monkeypatch):
    """Force one grouping of the products for every convolution (kernel-1 convolutions are one product either way)."""
    monkeypatch.setattr(tcn, "_IM2COL_MAX_BYTES", 0 if request.param == "taps" else 1 << 60)
    monkeypatch.setattr(tcn, "_TAPS_MIN_CHANNELS", 0)
    return request.param


@pytest.mark.parametrize("masked", [False, True], ids=["fixed", "masked"])
@pytest.mark.parametrize("members", [1, 3])
@pytest.mark.parametrize("name,spec,steps", SIZES, ids=[s[0] for s in SIZES])
def test_forward_and_gradients_match_a_float64_reference(name, spec, steps, members, masked, grouping):
    net = TCN(
        spec, torch.Generator().manual_seed(1), init="cited_code", members=members
    )  # larger weights than N(0, 0.01)
    g = torch.Generator().manual_seed(2)
    batch = 5
    x = torch.randn(members, batch, steps, spec.in_channels, generator=g, dtype=torch.float64)
    lengths = torch.randint(1, steps + 1, (batch,), generator=g) if masked else None
    _check(net, x, lengths, None)


@pytest.mark.parametrize("name,spec,steps", SIZES, ids=[s[0] for s in SIZES])
def test_dropout_matches_the_reference_with_the_same_draws(name, spec, steps, grouping):
    """Masks are drawn from the dropout generator in the order conv1, conv2 of each block in turn,
    each of shape (K, C, B, T), before anything is computed."""
    members, batch = 3, 4
    net = TCN(
        spec,
        torch.Generator().manual_seed(1),
        init="cited_code",
        dropout=0.3,
        dropout_generator=torch.Generator().manual_seed(9),
        members=members,
    ).train()
    draws = torch.Generator().manual_seed(9)
    scales = [
        (torch.rand((members, spec.channels, batch, steps), generator=draws) >= 0.3) / 0.7
        for _ in range(2 * spec.levels)
    ]
    x = torch.randn(
        members, batch, steps, spec.in_channels, generator=torch.Generator().manual_seed(2), dtype=torch.float64
    )
    _check(net, x, None, scales)


def test_prediction_without_grad_equals_the_training_forward():
    net = TCN(TCNSpec(3, 12, 3, 7), torch.Generator().manual_seed(1), init="cited_code")
    x = torch.randn(1, 40, 200, 3, generator=torch.Generator().manual_seed(3))
    with torch.no_grad():
        a = net.forward_members(x)
    assert torch.equal(a, net.forward_members(x).detach())


def test_both_groupings_are_used_at_table1_sizes():
    # Which grouping a batch gets is a size rule; the tests above force each. This pins the rule to
    # the sizes that matter: Pendulum-xy's return model (16 pairs) on tap products but for its first
    # convolution (3 input channels), Copy Memory's on im2col.
    assert tcn._conv(12, 7, 32 * 206, 1) is tcn._Taps
    assert tcn._conv(3, 7, 32 * 206, 1) is tcn._Im2col
    assert tcn._conv(4, 7, 32 * 13, 1) is tcn._Im2col
    assert tcn._conv(32, 1, 32 * 200, 1) is tcn._Im2col  # kernel 1: a plain product
