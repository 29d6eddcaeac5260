"""Variable-length episodes: a padded episode's predicted return is the unpadded one's."""

from __future__ import annotations

import pytest
import torch

from pbrl.models.tcn import TCN, TCNSpec, masked_sum


@pytest.mark.parametrize("kernel_size", [7, 1])
def test_padded_prediction_equals_unpadded(kernel_size):
    spec = TCNSpec(in_channels=5, channels=6, levels=3, kernel_size=kernel_size)
    net = TCN(spec, generator=torch.Generator().manual_seed(0))
    with torch.no_grad():  # larger weights than N(0, 0.01), so that the padding would matter
        for p in net.parameters():
            p.mul_(30.0)
    g = torch.Generator().manual_seed(1)
    lengths = [13, 1, 40, 27]
    episodes = [torch.randn(1, t, 5, generator=g) for t in lengths]
    alone = torch.cat([net.predict_returns(x) for x in episodes])
    padded = torch.zeros(len(lengths), 40, 5)
    for i, x in enumerate(episodes):
        padded[i, : x.shape[1]] = x
        padded[i, x.shape[1] :] = 7.0  # any padding value: it must not matter
    masked = net.predict_returns(padded, torch.tensor(lengths))
    torch.testing.assert_close(masked, alone, rtol=1e-5, atol=1e-6)
    unmasked = net.predict_returns(padded)
    assert not torch.allclose(unmasked[:2], alone[:2], rtol=1e-3)  # without the mask the padding counts


def test_padded_steps_get_no_gradient():
    net = TCN(TCNSpec(3, 4, 2, 3), generator=torch.Generator().manual_seed(2))
    x = torch.randn(2, 10, 3, generator=torch.Generator().manual_seed(3), requires_grad=True)
    net.predict_returns(x, torch.tensor([4, 10])).sum().backward()
    assert (x.grad[0, 4:] == 0).all() and (x.grad[0, :4] != 0).any() and (x.grad[1] != 0).any()


def test_masked_sum_by_hand():
    per_step = torch.tensor([[[1.0, 2.0, 4.0], [8.0, 16.0, 32.0]]])  # (K=1, B=2, T=3)
    assert masked_sum(per_step, torch.tensor([2, 3])).tolist() == [[3.0, 56.0]]
    assert masked_sum(per_step, None).tolist() == [[7.0, 56.0]]
