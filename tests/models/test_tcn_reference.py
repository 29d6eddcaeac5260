"""The reference TCN (`pbrl.models.tcn_reference`) against torch's own modules: the TCN's
parameters live in weight-normed `nn.Conv1d`s and an `nn.Linear`; run through those modules (torch's
weight-norm parametrization, its padding-free convolution after a left pad), a one-member net must
give the reference's outputs. Together with tests/models/test_tcn_fast.py this ties the fast path to
PyTorch's reading of the same parameters."""

from __future__ import annotations

import pytest
import torch
from torch.nn import functional as F

from pbrl.models import tcn_reference
from pbrl.models.tcn import TCN, TCNSpec

SIZES = [(TCNSpec(2, 4, 2, 7), 7), (TCNSpec(2, 10, 2, 1), 7), (TCNSpec(3, 12, 3, 7), 50), (TCNSpec(3, 32, 3, 1), 50)]


def _through_modules(net: TCN, x: torch.Tensor) -> torch.Tensor:
    """x (B, T, C_in) -> (B, T), with the net's own torch modules, one block at a time."""
    h = x.transpose(1, 2)
    for i, block in enumerate(net.blocks):
        inp, d = h, 2**i
        for conv in (block.conv1.conv, block.conv2.conv):
            h = torch.relu(conv(F.pad(h, ((conv.kernel_size[0] - 1) * d, 0))))
        h = torch.relu(h + (block.downsample(inp) if block.downsample is not None else inp))
    return net.head(h.transpose(1, 2))[..., 0]


@pytest.mark.parametrize("spec,steps", SIZES, ids=["cm-return", "cm-reward", "pxy-return", "pxy-reward"])
def test_reference_equals_the_nets_own_torch_modules(spec, steps):
    net = TCN(spec, torch.Generator().manual_seed(4), init="cited_code").double()
    x = torch.randn(5, steps, spec.in_channels, generator=torch.Generator().manual_seed(5), dtype=torch.float64)
    with torch.no_grad():
        ref = tcn_reference.forward(net.state_dict(), x[None])[0]
        torch.testing.assert_close(ref, _through_modules(net, x), rtol=1e-12, atol=1e-12)


def test_predicted_returns_sum_each_episodes_own_steps():
    out = torch.tensor([[1.0, 2.0, 4.0], [8.0, 16.0, 32.0]])
    assert tcn_reference.predicted_returns(out).tolist() == [7.0, 56.0]
    assert tcn_reference.predicted_returns(out, torch.tensor([1, 3])).tolist() == [1.0, 56.0]
