"""model.init and model.dropout: the two starts and Bai et al.'s dropout, against hand expectations."""

import math

import pytest
import torch

from pbrl.models.tcn import TCN, TCNSpec

SPEC = TCNSpec(3, 12, 3, 7)  # Pendulum-xy return model: level 0 has a 1x1 downsample (3 -> 12)


def _convs(net):
    for block in net.blocks:
        for conv in (block.conv1, block.conv2):
            yield conv.conv
        if block.downsample is not None:
            yield block.downsample


@torch.no_grad()
def test_normal_init_draws_every_weight_from_n_0_001():
    net = TCN(SPEC, torch.Generator().manual_seed(0), init="normal_0.01")
    v = torch.cat(
        [c.parametrizations.weight.original1.flatten() for c in _convs(net) if hasattr(c, "parametrizations")]
    )
    assert abs(float(v.std()) - 0.01) < 0.0005  # ~13k draws: sd of the sd estimate ~6e-5


@torch.no_grad()
def test_cited_code_init_is_pytorch_default_for_weight_normed_convs_and_normal_elsewhere():
    net = TCN(SPEC, torch.Generator().manual_seed(0), init="cited_code")
    for block in net.blocks:
        for conv in (block.conv1.conv, block.conv2.conv):
            v = conv.parametrizations.weight.original1
            fan_in = v.shape[1] * v.shape[2]
            bound = 1 / math.sqrt(fan_in)  # kaiming_uniform(a=sqrt(5)): gain sqrt(1/3) * sqrt(3 / fan_in)
            assert float(v.abs().max()) <= bound
            assert abs(float(v.std()) - bound / math.sqrt(3)) < 0.1 * bound / math.sqrt(3)  # sd of U(-b, b)
            g = conv.parametrizations.weight.original0
            torch.testing.assert_close(g, v.norm(dim=(1, 2), keepdim=True))  # the weight is v itself
            torch.testing.assert_close(conv.weight, v)
    down = net.blocks[0].downsample.weight
    assert abs(float(down.std()) - 0.01) < 0.004 and abs(float(net.head.weight.std()) - 0.01) < 0.005


def test_inits_differ_and_unknown_init_is_an_error():
    a = TCN(SPEC, torch.Generator().manual_seed(0), init="normal_0.01")
    b = TCN(SPEC, torch.Generator().manual_seed(0), init="cited_code")
    assert not torch.equal(a.blocks[1].conv1.conv.weight, b.blocks[1].conv1.conv.weight)
    with pytest.raises(ValueError, match="init"):
        TCN(SPEC, init="xavier")


def test_dropout_only_in_training_and_from_its_own_generator():
    x = torch.randn(8, 50, 3, generator=torch.Generator().manual_seed(1))
    plain = TCN(SPEC, torch.Generator().manual_seed(0))
    drop = TCN(SPEC, torch.Generator().manual_seed(0), dropout=0.2, dropout_generator=torch.Generator().manual_seed(7))
    drop.eval()
    torch.testing.assert_close(drop(x), plain(x), rtol=0, atol=0)  # eval: no dropout at all
    drop.train()
    torch.manual_seed(123)  # the global generator must not matter
    y1 = drop(x)
    again = TCN(
        SPEC, torch.Generator().manual_seed(0), dropout=0.2, dropout_generator=torch.Generator().manual_seed(7)
    ).train()
    torch.manual_seed(999)
    assert torch.equal(again(x), y1)  # same dropout stream, same masks
    assert not torch.allclose(y1, plain(x))


def test_dropout_zeroes_the_stated_fraction_and_rescales():
    block = TCN(SPEC, dropout=0.2, dropout_generator=torch.Generator().manual_seed(3)).train().blocks[1]
    h = torch.ones(200_000)
    out = h * block.dropout_scale(h.shape)
    zero = float((out == 0).double().mean())
    assert abs(zero - 0.2) < 4 * math.sqrt(0.2 * 0.8 / h.numel())  # binomial bound
    torch.testing.assert_close(out[out != 0], torch.full_like(out[out != 0], 1 / 0.8))
