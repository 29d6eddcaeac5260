"""Temporal convolutional net of Bai et al. (2018), read as a return model.

Input (B, T, C_in) per-step features (observation and action); output (B, T) per-step values
whose sum over T is the predicted return. With kernel size 1 every output depends on one step
only, which turns the same net into the reward model of the ablation.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import nn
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
    """Dilated convolution padded on the left only, so output t sees inputs <= t. Weight-normed."""

    def __init__(self, c_in: int, c_out: int, kernel_size: int, dilation: int):
        super().__init__()
        self.pad = (kernel_size - 1) * dilation
        self.conv = weight_norm(nn.Conv1d(c_in, c_out, kernel_size, dilation=dilation))

    def forward(self, x: torch.Tensor) -> torch.Tensor:  # (B, C_in, T) -> (B, C_out, T)
        return self.conv(nn.functional.pad(x, (self.pad, 0)))


class TemporalBlock(nn.Module):
    """Two causal convolutions with ReLU and a residual connection (1x1 conv where widths differ).

    Bai et al.'s block also has dropout; the paper does not mention it, so it is left out.
    """

    def __init__(self, c_in: int, c_out: int, kernel_size: int, dilation: int):
        super().__init__()
        self.conv1 = CausalConv1d(c_in, c_out, kernel_size, dilation)
        self.conv2 = CausalConv1d(c_out, c_out, kernel_size, dilation)
        self.downsample = nn.Conv1d(c_in, c_out, 1) if c_in != c_out else None

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        out = torch.relu(self.conv1(x))
        out = torch.relu(self.conv2(out))
        res = x if self.downsample is None else self.downsample(x)
        return torch.relu(out + res)


class TCN(nn.Module):
    """Stacked temporal blocks with dilation 2^i and a linear head C -> 1 at every step."""

    def __init__(self, spec: TCNSpec, generator: torch.Generator | None = None):
        super().__init__()
        self.spec = spec
        blocks, c_in = [], spec.in_channels
        for i in range(spec.levels):
            blocks.append(TemporalBlock(c_in, spec.channels, spec.kernel_size, 2**i))
            c_in = spec.channels
        self.blocks = nn.Sequential(*blocks)
        self.head = nn.Linear(spec.channels, 1)
        self._init(generator)

    @torch.no_grad()
    def _init(self, generator: torch.Generator | None) -> None:
        # Bai et al.'s initialisation: N(0, 0.01) for convolution and head weights; biases keep
        # PyTorch's default. Drawn from the run's model generator so one seed fixes the net.
        for module in self.modules():
            if isinstance(module, (nn.Conv1d, nn.Linear)):
                weight = module.parametrizations.weight.original1 if hasattr(module, "parametrizations") else module.weight
                weight.normal_(0.0, 0.01, generator=generator)
                bound = 1.0 / (weight[0].numel() ** 0.5)
                module.bias.uniform_(-bound, bound, generator=generator)
                if hasattr(module, "parametrizations"):
                    # weight norm's gain g = ||v|| per output channel reproduces the drawn weight.
                    v = module.parametrizations.weight.original1
                    module.parametrizations.weight.original0.copy_(v.norm(dim=(1, 2), keepdim=True))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """x (B, T, C_in) -> per-step outputs (B, T)."""
        h = self.blocks(x.transpose(1, 2))
        return self.head(h.transpose(1, 2)).squeeze(-1)

    def predict_returns(self, x: torch.Tensor) -> torch.Tensor:
        """x (B, T, C_in) -> predicted returns (B,): the per-step outputs summed."""
        return self.forward(x).sum(dim=1)


def parameter_count(module: nn.Module) -> int:
    return sum(p.numel() for p in module.parameters())
