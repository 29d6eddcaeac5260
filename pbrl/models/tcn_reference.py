"""The TCN written the straightforward way: the readable statement of the net.

`pbrl.models.tcn.TCN` computes this net with a hand-written forward and backward (matrix products
on a padded buffer) for speed; the tests hold it to this reference, outputs and every gradient.
Nothing here is used by a run.

Bai et al.'s temporal block, per ensemble member m (rows m*C .. (m+1)*C - 1 of every weight):

    for level i (dilation d = 2^i):
        h1 = relu(conv1d(pad_left(h, (K - 1) d), W1, b1, dilation=d))        W = g * v / ||v||
        h2 = relu(conv1d(pad_left(h1, (K - 1) d), W2, b2, dilation=d))        (weight norm)
        h  = relu(h2 + (conv1d(h, W_down, b_down) if the width changes else h))
    out_t = head_m . h_t + b_m                                                at every step t
    predicted return = sum of out_t over the episode's steps

with optional dropout factors after each ReLU of a block (0 or 1 / (1 - p), drawn by the caller).
"""

from __future__ import annotations

import torch
from torch.nn import functional as F


def weight_normed(g: torch.Tensor, v: torch.Tensor) -> torch.Tensor:
    """g (C_out, 1, 1), v (C_out, C_in, K) -> g * v / ||v||, the norm over each output row."""
    return g * v / v.norm(dim=(1, 2), keepdim=True)


def forward(params: dict[str, torch.Tensor], x: torch.Tensor, scales: list[torch.Tensor] | None = None) -> torch.Tensor:
    """Per-step outputs of every member.

    params: a TCN's state dict (`TCN.state_dict()`, any float dtype; the kernel size, widths,
    levels and members are read from the shapes). x (K, B, T, C_in) -> (K, B, T).
    scales: None, or one dropout factor per ReLU of the blocks (conv1 then conv2 of each level),
    each (K, C, B, T).
    """
    members, channels = params["head.weight"].shape
    levels = 1 + max(int(name.split(".")[1]) for name in params if name.startswith("blocks."))
    outs = []
    for m in range(members):
        rows = slice(m * channels, (m + 1) * channels)
        h = x[m].transpose(1, 2)  # (B, C_in, T)
        for i in range(levels):
            stem, dilation, inp = f"blocks.{i}", 2**i, h
            for j, conv in enumerate(("conv1", "conv2")):
                g = params[f"{stem}.{conv}.conv.parametrizations.weight.original0"][rows]
                v = params[f"{stem}.{conv}.conv.parametrizations.weight.original1"][rows]
                pad = (v.shape[2] - 1) * dilation
                h = torch.relu(
                    F.conv1d(
                        F.pad(h, (pad, 0)),
                        weight_normed(g, v),
                        params[f"{stem}.{conv}.conv.bias"][rows],
                        dilation=dilation,
                    )
                )
                if scales is not None:
                    h = h * scales[2 * i + j][m].transpose(0, 1)  # (C, B, T) -> (B, C, T)
            if f"{stem}.downsample.weight" in params:
                inp = F.conv1d(inp, params[f"{stem}.downsample.weight"][rows], params[f"{stem}.downsample.bias"][rows])
            h = torch.relu(h + inp)
        outs.append(h.transpose(1, 2) @ params["head.weight"][m] + params["head.bias"][m])  # (B, T)
    return torch.stack(outs)


def predicted_returns(outputs: torch.Tensor, lengths: torch.Tensor | None = None) -> torch.Tensor:
    """outputs (..., B, T), lengths (B,) or None -> (..., B): the sum over each episode's own steps."""
    if lengths is None:
        return outputs.sum(-1)
    keep = torch.arange(outputs.shape[-1]) < lengths[:, None]  # (B, T)
    return (outputs * keep).sum(-1)
