"""Temporal convolutional net of Bai et al. (2018), read as a return model.

Input (B, T, C_in) per-step features (observation and action); output (B, T) per-step values
whose sum over T is the predicted return. With kernel size 1 every output depends on one step
only, which turns the same net into the reward model of the ablation.

`members` = K > 1 makes one module of K independent TCNs (an ensemble): every convolution is a
grouped convolution with K groups, so one forward and one backward run all members at once.
Member k's parameters are rows k*C .. (k+1)*C - 1 of each weight; `forward_members` maps
(K, B, T, C_in) to (K, B, T). With K = 1 the net, its state dict and its numbers are the plain TCN's.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import nn
from torch.nn import functional as F
from torch.nn.utils.parametrizations import weight_norm


@dataclass(frozen=True)
class TCNSpec:
    in_channels: int
    channels: int
    levels: int
    kernel_size: int

    @property
    def receptive_field_table1(self) -> int:
        """The paper's Table 1 formula (K - 1)(2^L - 1) + 1: 19 (Copy Memory) and 43 (Pendulum-xy)."""
        return (self.kernel_size - 1) * (2**self.levels - 1) + 1

    @property
    def receptive_field(self) -> int:
        """What the net really sees: 2(K - 1)(2^L - 1) + 1 steps (37 and 85 for Table 1's sizes).

        Each level has two dilated convolutions of Bai et al.'s block, and Table 1's parameter
        counts need both, so each level widens the field by 2(K - 1)·2^i, not (K - 1)·2^i as the
        paper's formula counts. Both numbers are logged.
        """
        return 2 * (self.kernel_size - 1) * (2**self.levels - 1) + 1


class CausalConv1d(nn.Module):
    """Dilated convolution padded on the left only, so output t sees inputs <= t. Weight-normed.

    The forward pass computes the weight-normed weight with the very op weight_norm's
    parametrization uses (``torch._weight_norm(v, g, 0)``) and calls the convolution directly:
    the same numbers, without the parametrization and module-call overhead per step.
    """

    def __init__(self, c_in: int, c_out: int, kernel_size: int, dilation: int, groups: int = 1):
        super().__init__()
        self.pad = (kernel_size - 1) * dilation
        self.groups = groups  # ensemble members; c_in, c_out are per member
        self.conv = weight_norm(nn.Conv1d(groups * c_in, groups * c_out, kernel_size, dilation=dilation, groups=groups))

    def weight(self) -> torch.Tensor:
        p = self.conv.parametrizations.weight
        return torch._weight_norm(p.original1, p.original0, 0)  # g = original0, v = original1

    def forward(self, x: torch.Tensor) -> torch.Tensor:  # (B, C_in, T) -> (B, C_out, T)
        conv = self.conv
        return F.conv1d(F.pad(x, (self.pad, 0)), self.weight(), conv.bias, conv.stride, 0, conv.dilation, self.groups)

    def forward_folded(self, x: torch.Tensor) -> torch.Tensor:  # (1, C_in, B, T) -> (1, C_out, B, T), channels last
        conv = self.conv
        x = F.pad(x, (self.pad, 0)).contiguous(memory_format=torch.channels_last)
        weight = self.weight().unsqueeze(2).contiguous(memory_format=torch.channels_last)
        return F.conv2d(x, weight, conv.bias, 1, 0, (1, conv.dilation[0]), self.groups)


class TemporalBlock(nn.Module):
    """Two causal convolutions with ReLU and a residual connection (1x1 conv where widths differ).

    Dropout after each ReLU as in Bai et al.'s block, with probability `dropout` (default 0: the
    paper does not mention it), only in training mode. Masks are drawn from `generator`, the
    run's own stream, never from torch's global generator.
    """

    def __init__(self, c_in: int, c_out: int, kernel_size: int, dilation: int, dropout: float = 0.0,
                 generator: torch.Generator | None = None, groups: int = 1):  # fmt: skip
        super().__init__()
        self.groups = groups
        self.conv1 = CausalConv1d(c_in, c_out, kernel_size, dilation, groups)
        self.conv2 = CausalConv1d(c_out, c_out, kernel_size, dilation, groups)
        self.downsample = nn.Conv1d(groups * c_in, groups * c_out, 1, groups=groups) if c_in != c_out else None
        self.dropout = dropout
        self.generator = generator

    def _drop(self, h: torch.Tensor) -> torch.Tensor:
        if not self.training or self.dropout == 0.0:
            return h
        keep = torch.rand(h.shape, generator=self.generator) >= self.dropout
        return h * keep / (1.0 - self.dropout)  # inverted dropout: the expectation is unchanged

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        out = self._drop(torch.relu(self.conv1.forward(x)))
        out = self._drop(torch.relu(self.conv2.forward(out)))
        res = x if self.downsample is None else F.conv1d(x, self.downsample.weight, self.downsample.bias, 1, 0, 1, self.groups)
        return torch.relu(out + res)

    def forward_folded(self, x: torch.Tensor) -> torch.Tensor:  # (1, C_in, B, T) -> (1, C_out, B, T)
        out = self._drop(torch.relu(self.conv1.forward_folded(x)))
        out = self._drop(torch.relu(self.conv2.forward_folded(out)))
        if self.downsample is None:
            res = x
        else:
            weight = self.downsample.weight.unsqueeze(2).contiguous(memory_format=torch.channels_last)
            res = F.conv2d(x, weight, self.downsample.bias, 1, 0, 1, self.groups)
        return torch.relu(out + res)


INITS = ("normal_0.01", "cited_code")

# Batch-folded convolutions (the default): the same function as per-episode conv1d, about twice
# as fast on one CPU core for Table 1's sizes (benchmarks/speed.py), rounded differently (output
# differences ~1e-8). FOLDED = False gives the per-episode conv1d path, whose numbers are those of
# pbrl before the change bit for bit.
FOLDED = True


class TCN(nn.Module):
    """Stacked temporal blocks with dilation 2^i and a linear head C -> 1 at every step.

    folded (default `FOLDED`): run each convolution once over the whole batch, as a (1, K) conv2d
    over a (1, C, B, T) tensor in channels-last memory (which is the (B, T, C) input's own layout),
    instead of conv1d over (B, C, T), which oneDNN computes episode by episode at a fixed cost
    each. Same parameters and state dict, same function, different rounding.
    """

    def __init__(
        self,
        spec: TCNSpec,
        generator: torch.Generator | None = None,
        folded: bool | None = None,
        init: str = "normal_0.01",
        dropout: float = 0.0,
        dropout_generator: torch.Generator | None = None,
        members: int = 1,
    ):
        super().__init__()
        if init not in INITS:
            raise ValueError(f"init={init!r}; allowed: {', '.join(INITS)}")
        if members < 1:
            raise ValueError(f"members={members!r}; allowed: an integer >= 1")
        self.spec = spec
        self.members = members
        self.folded = FOLDED if folded is None else folded
        self.dropout_generator = dropout_generator
        blocks, c_in = [], spec.in_channels
        for i in range(spec.levels):
            blocks.append(TemporalBlock(c_in, spec.channels, spec.kernel_size, 2**i, dropout, dropout_generator, members))
            c_in = spec.channels
        self.blocks = nn.Sequential(*blocks)
        self.head = nn.Linear(spec.channels, members)  # row k: member k's head C -> 1
        for member in range(members):
            self._init(generator, init, member)

    @torch.no_grad()
    def _init(self, generator: torch.Generator | None, init: str, member: int = 0) -> None:
        # Drawn from the run's model generator so one seed fixes the net; biases always keep
        # PyTorch's default U(-1/sqrt(fan_in), 1/sqrt(fan_in)).
        # normal_0.01: every convolution and head weight N(0, 0.01), as Bai et al.'s code intends.
        # cited_code: what that code really does. It calls weight.normal_(0, 0.01) on convolutions
        #   wrapped in weight norm, whose forward recomputes the weight from g and v, so the call has
        #   no effect: their v keeps PyTorch's default U(-1/sqrt(fan_in), 1/sqrt(fan_in)) (kaiming
        #   uniform with a = sqrt(5)), g = ||v||; only the 1x1 downsample and the head get N(0, 0.01).
        # Members are drawn one after another, each exactly as a lone TCN would be (into a fresh
        # tensor of one member's shape, then copied into its rows): K members = K TCNs built in turn.
        for module in self.modules():
            if isinstance(module, (nn.Conv1d, nn.Linear)):
                normed = hasattr(module, "parametrizations")
                weight = module.parametrizations.weight.original1 if normed else module.weight
                rows = slice(member * weight.shape[0] // self.members, (member + 1) * weight.shape[0] // self.members)
                w, b = torch.empty_like(weight[rows]), torch.empty_like(module.bias[rows])
                bound = 1.0 / (weight[0].numel() ** 0.5)
                if init == "cited_code" and normed:
                    w.uniform_(-bound, bound, generator=generator)
                else:
                    w.normal_(0.0, 0.01, generator=generator)
                b.uniform_(-bound, bound, generator=generator)
                weight[rows], module.bias[rows] = w, b
                if normed:
                    # weight norm's gain g = ||v|| per output channel reproduces the drawn weight.
                    module.parametrizations.weight.original0[rows] = w.norm(dim=(1, 2), keepdim=True)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """x (B, T, C_in) -> per-step outputs (B, T) (one member)."""
        if self.members != 1:
            raise ValueError(f"forward is for one member; this net has {self.members}: use forward_members")
        return self.forward_members(x.unsqueeze(0))[0]

    def forward_members(self, x: torch.Tensor) -> torch.Tensor:
        """x (K, B, T, C_in), member k's inputs in x[k] -> per-step outputs (K, B, T)."""
        k, b, t, c_in = x.shape
        x = x.permute(1, 2, 0, 3).reshape(b, t, k * c_in)  # (B, T, K*C_in); a view when K = 1
        if self.folded:
            h = x.unsqueeze(0).permute(0, 3, 1, 2)  # (1, K*C_in, B, T), channels-last strides: no copy
            for block in self.blocks:
                h = block.forward_folded(h)
            h = h[0].permute(1, 2, 0)  # (B, T, K*C)
        else:
            h = x.transpose(1, 2)  # (B, K*C_in, T)
            for block in self.blocks:
                h = block.forward(h)
            h = h.transpose(1, 2)
        if k == 1:
            return F.linear(h, self.head.weight, self.head.bias).squeeze(-1).unsqueeze(0)
        h = h.reshape(b, t, k, self.spec.channels)
        return torch.einsum("btkc,kc->kbt", h, self.head.weight) + self.head.bias[:, None, None]

    def predict_returns(self, x: torch.Tensor, lengths: torch.Tensor | None = None) -> torch.Tensor:
        """x (B, T, C_in) -> predicted returns (B,): the per-step outputs summed (one member).
        lengths (B,): episode b has lengths[b] real steps, the rest padding (`masked_sum`)."""
        return masked_sum(self.forward(x), lengths)

    def predict_member_returns(self, x: torch.Tensor, lengths: torch.Tensor | None = None) -> torch.Tensor:
        """x (K, B, T, C_in) -> each member's predicted returns (K, B); lengths (B,) as above."""
        return masked_sum(self.forward_members(x), lengths)


def masked_sum(per_step: torch.Tensor, lengths: torch.Tensor | None) -> torch.Tensor:
    """(..., B, T) per-step outputs -> (..., B) their sums over the first lengths[..., b] steps;
    lengths (B,) or (..., B), broadcast against the leading dimensions.

    Episodes of different lengths are padded at the end. The convolutions are causal, so padding
    after an episode's last step changes none of its outputs; the mask drops the padded steps'
    own outputs (which the biases make non-zero), so they contribute nothing to the return and
    get no gradient. lengths None: every step counts."""
    if lengths is None:
        return per_step.sum(dim=-1)
    steps = torch.arange(per_step.shape[-1], device=per_step.device)
    return torch.where(steps < lengths.unsqueeze(-1), per_step, 0.0).sum(dim=-1)


def parameter_count(module: nn.Module) -> int:
    return sum(p.numel() for p in module.parameters())
