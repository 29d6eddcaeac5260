"""Temporal convolutional net of Bai et al. (2018), read as a return model.

Input (B, T, C_in) per-step features (observation and action); output (B, T) per-step values
whose sum over T is the predicted return. With kernel size 1 every output depends on one step
only, which turns the same net into the reward model of the ablation.

`members` = K > 1 makes one module of K independent TCNs (an ensemble): every convolution is a
grouped convolution with K groups, so one forward and one backward run all members at once.
Member k's parameters are rows k*C .. (k+1)*C - 1 of each weight; `forward_members` maps
(K, B, T, C_in) to (K, B, T). With K = 1 the net and its state dict are the plain TCN's.

The modules hold the parameters (their names and shapes are the state dict that checkpoints and
artifacts store); the arithmetic is one autograd Function for the whole net (`_ConvStack`), whose
forward and backward are written out as matrix products, see there.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import nn
from torch.nn.utils.parametrizations import weight_norm

from pbrl.config.choices import INITS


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

    Holds the parameters (a weight-normed ``nn.Conv1d``, whose state dict keys the checkpoints
    use); the TCN computes with them, padding (kernel - 1) * dilation steps on the left. `weight`
    is the weight-normed weight, computed with the very op weight_norm's parametrization uses
    (``torch._weight_norm(v, g, 0)``).
    """

    def __init__(self, c_in: int, c_out: int, kernel_size: int, dilation: int, groups: int = 1):
        super().__init__()  # groups: ensemble members; c_in, c_out are per member
        self.conv = weight_norm(nn.Conv1d(groups * c_in, groups * c_out, kernel_size, dilation=dilation, groups=groups))

    def weight(self) -> torch.Tensor:  # (K*C_out, C_in, kernel)
        p = self.conv.parametrizations.weight
        return torch._weight_norm(p.original1, p.original0, 0)  # g = original0, v = original1


class TemporalBlock(nn.Module):
    """Two causal convolutions with ReLU and a residual connection (1x1 conv where widths differ).

    Dropout after each ReLU as in Bai et al.'s block, with probability `dropout` (default 0: the
    paper does not mention it), only in training mode. Masks are drawn from `generator`, the
    run's own stream, never from torch's global generator.
    """

    def __init__(
        self,
        c_in: int,
        c_out: int,
        kernel_size: int,
        dilation: int,
        dropout: float = 0.0,
        generator: torch.Generator | None = None,
        groups: int = 1,
    ):
        super().__init__()
        self.conv1 = CausalConv1d(c_in, c_out, kernel_size, dilation, groups)
        self.conv2 = CausalConv1d(c_out, c_out, kernel_size, dilation, groups)
        self.downsample = nn.Conv1d(groups * c_in, groups * c_out, 1, groups=groups) if c_in != c_out else None
        self.dropout = dropout
        self.generator = generator

    def dropout_scale(self, shape: tuple[int, ...]) -> torch.Tensor | None:
        """The factor (shape) each ReLU output is multiplied by: 0 (dropped, probability `dropout`)
        or 1 / (1 - dropout) (inverted dropout: the expectation is unchanged); None when off."""
        if not self.training or self.dropout == 0.0:
            return None
        keep = torch.rand(shape, generator=self.generator) >= self.dropout
        return keep / (1.0 - self.dropout)


class TCN(nn.Module):
    """Stacked temporal blocks with dilation 2^i and a linear head C -> 1 at every step."""

    def __init__(
        self,
        spec: TCNSpec,
        generator: torch.Generator | None = None,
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
        self.dropout_generator = dropout_generator
        blocks, c_in = [], spec.in_channels
        for i in range(spec.levels):
            blocks.append(
                TemporalBlock(c_in, spec.channels, spec.kernel_size, 2**i, dropout, dropout_generator, members)
            )
            c_in = spec.channels
        self.blocks = nn.Sequential(*blocks)
        self.head = nn.Linear(spec.channels, members)  # row k: member k's head C -> 1
        self._levels = tuple((spec.kernel_size, 2**i, block.downsample is not None) for i, block in enumerate(blocks))
        self._dropout = dropout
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
        params = []
        for block in self.blocks:
            conv1, conv2 = block.conv1, block.conv2
            params += (conv1.weight(), conv1.conv.bias, conv2.weight(), conv2.conv.bias)
            if block.downsample is not None:
                params += (block.downsample.weight, block.downsample.bias)
        params += (self.head.weight, self.head.bias)
        scales = None
        if self._dropout and self.training:
            shape = (x.shape[0], self.spec.channels, x.shape[1], x.shape[2])
            scales = tuple(
                block.dropout_scale(shape) for block in self.blocks for _ in range(2)
            )  # conv1's, then conv2's
        return _ConvStack.apply(x, self._levels, scales, *params)

    def predict_returns(self, x: torch.Tensor, lengths: torch.Tensor | None = None) -> torch.Tensor:
        """x (B, T, C_in) -> predicted returns (B,): the per-step outputs summed (one member).
        lengths (B,): episode b has lengths[b] real steps, the rest padding (`masked_sum`)."""
        return masked_sum(self.forward(x), lengths)

    def predict_member_returns(self, x: torch.Tensor, lengths: torch.Tensor | None = None) -> torch.Tensor:
        """x (K, B, T, C_in) -> each member's predicted returns (K, B); lengths (B,) as above."""
        return masked_sum(self.forward_members(x), lengths)


# -- the arithmetic -------------------------------------------------------------------------------
#
# Layout: every activation is (K, C, R), member-major channels, with R = B * (P + T) columns: each
# episode's T steps preceded by P zero columns, P = (kernel - 1) * dilation of the level that reads
# it. A causal convolution is then, per member, the sum over the kernel's taps j of the products
# W_j (C_out, C_in) @ X[:, j*d : j*d + R - P], X's columns seen through strided views: no padding
# op per convolution, and one product covers the whole batch. Output column P + n is layout
# column n; columns that fall on another episode's padding are computed too (a few per cent of the
# work) and set to zero after the ReLU, which is what the next convolution's padding needs.
# Channels first (C rows, time along the row) is the orientation in which MKL's sgemm is fastest
# for these shapes (4..32 rows, thousands of columns). The backward is the same products
# transposed; the padding columns' gradients are dropped by the ReLU masks (the activations are 0
# there) and by taking only the real steps' columns where a gradient leaves a level.
# ReLU's backward is aten's threshold_backward: (grad, out, 0) -> grad where out > 0, else 0.

_threshold_backward = torch.ops.aten.threshold_backward.default
_threshold_backward_into = torch.ops.aten.threshold_backward.grad_input


def _steps(buf: torch.Tensor, b: int, pad: int) -> torch.Tensor:
    """(K, C, B * (pad + T)) -> the real steps' view (K, C, B, T)."""
    k, c, r = buf.shape
    return buf.view(k, c, b, r // b)[..., pad:] if pad else buf.view(k, c, b, r // b)


def _zero_pads(buf: torch.Tensor, b: int, pad: int) -> None:
    if pad:
        k, c, r = buf.shape
        buf.view(k, c, b, r // b)[..., :pad].zero_()


# Two ways to group a convolution's products, the same sums in another order: `_Taps` (kernel
# products of (C_out, C_in) by (C_in, n) per member, accumulated into the output: no copy of the
# input, best for long batches of wide inputs, where an im2col matrix of C_in*kernel rows would not
# fit in L2) and `_Im2col` (one batched product with the (K, C_in*kernel, n) im2col matrix: a few
# ops per convolution whatever the kernel and members, best for short batches, where the per-op
# cost dominates, and for narrow inputs (C_in < 8), whose tap products would be mostly memory
# traffic; with kernel 1 it is a plain product, no copy). `_conv` picks by these sizes (measured on
# one core: Pendulum-xy's first convolution, C_in = 3, and all of Copy Memory run on im2col).
_IM2COL_MAX_BYTES = 512 * 1024
_TAPS_MIN_CHANNELS = 8


def _conv(c_in: int, kernel: int, n: int, members: int):
    small = members * c_in * kernel * n * 4 <= _IM2COL_MAX_BYTES
    return _Im2col if kernel == 1 or small or c_in < _TAPS_MIN_CHANNELS else _Taps


def _tap_views(x: torch.Tensor, kernel: int, dilation: int, n: int) -> tuple[torch.Tensor, ...]:
    """x (C, R) -> the kernel views x[:, j*d : j*d + n], j = 0 .. kernel - 1."""
    return x.as_strided((kernel, x.shape[0], n), (dilation, x.stride(0), 1), x.storage_offset()).unbind(0)


def _relu_into(z: torch.Tensor, h: torch.Tensor | None, b: int, pad: int, scale: torch.Tensor | None) -> torch.Tensor:
    """relu(z) * scale into h (K, C, R)'s columns pad .. R - 1, h's padding columns zeroed; z (K, C, R - pad).
    pad 0: in place into z (h None)."""
    if pad:
        torch.clamp_min(z, 0.0, out=h[:, :, pad:])
        _zero_pads(h, b, pad)
    else:
        h = z.clamp_min_(0.0)
    if scale is not None:
        _steps(h, b, pad).mul_(scale)
    return h


class _Taps:
    """A convolution as `kernel` accumulated products per member (see `_conv`)."""

    @staticmethod
    def forward(x, weight, bias, kernel, dilation, pad, b, scale):
        """x (K, C_in, R) padded; weight (K*C_out, C_in, kernel), bias (K*C_out,), scale (K, C_out, B, T)
        or None -> h = relu(conv(x) + bias) * scale (K, C_out, R), padding columns zero; what backward needs."""
        members, _, r = x.shape
        c_out, c_in = weight.shape[0] // members, weight.shape[1]
        w = weight.view(members, c_out, c_in, kernel).permute(0, 3, 1, 2).contiguous()  # (K, kernel, C_out, C_in)
        n = r - pad
        h = x.new_empty(members, c_out, r)
        for hm, xm, wm in zip(h.unbind(0), x.unbind(0), w.unbind(0)):
            out, xs, ws = hm[:, pad:], _tap_views(xm, kernel, dilation, n), wm.unbind(0)
            torch.mm(ws[0], xs[0], out=out)
            for j in range(1, kernel):
                out.addmm_(ws[j], xs[j])
        h.add_(bias.view(members, c_out, 1)).clamp_min_(0.0)  # columns 0 .. pad - 1 hold garbage until zeroed
        _zero_pads(h, b, pad)
        if scale is not None:
            _steps(h, b, pad).mul_(scale)
        return h, (x, w, dilation, pad)

    @staticmethod
    def backward(g, saved, grad_x, need_x):
        """g (K, C_out, R) the gradient of conv(x) + bias, zero in padding columns -> the gradients
        of weight and bias; x's is added into grad_x (K, C_in, R) when given, else returned new when
        need_x (meaningful in the real steps' columns only)."""
        x, w, dilation, pad = saved
        members, kernel, c_out, c_in = w.shape
        r = x.shape[2]
        n = r - pad
        grad_w = x.new_empty(members, kernel, c_out, c_in)
        fresh = grad_x is None and need_x
        if fresh:
            grad_x = x.new_empty(members, c_in, r)
        for m, (gm, xm) in enumerate(zip(g.unbind(0), x.unbind(0))):
            gm = gm[:, pad:]
            taps = xm.as_strided(
                (kernel, n, c_in), (dilation, 1, r), xm.storage_offset()
            )  # tap j: xm[:, j*d : j*d + n].t()
            torch.bmm(gm.expand(kernel, c_out, n), taps, out=grad_w[m])
            if grad_x is not None:
                gx, ws = grad_x[m], w[m].transpose(1, 2).unbind(0)
                if fresh:  # the last tap covers columns pad .. r - 1; the first pad columns no real step reads
                    torch.mm(ws[kernel - 1], gm, out=gx[:, pad:])
                    gx[:, :pad].zero_()
                    kernel_left = kernel - 1
                else:
                    kernel_left = kernel
                for gxj, wj in zip(_tap_views(gx, kernel_left, dilation, n), ws):
                    gxj.addmm_(wj, gm)
        grad_w = grad_w.permute(0, 2, 3, 1).reshape(members * c_out, c_in, kernel)
        return grad_w, g.sum(2).view(-1), grad_x


class _Im2col:
    """A convolution as one batched product with its im2col matrix (see `_conv`)."""

    @staticmethod
    def forward(x, weight, bias, kernel, dilation, pad, b, scale):
        """As `_Taps.forward`."""
        members, c_in, r = x.shape
        c_out = weight.shape[0] // members
        n = r - pad
        cols = x  # (K, C_in*kernel, n), row c*kernel + j = x[:, c, j*d : j*d + n]: conv1d's weight order
        if kernel > 1:
            cols = x.as_strided((members, c_in, kernel, n), (c_in * r, r, dilation, 1), x.storage_offset()).reshape(
                members, -1, n
            )
        w = weight.view(members, c_out, c_in * kernel)
        z = torch.baddbmm(bias.view(members, c_out, 1), w, cols)
        return _relu_into(z, x.new_empty(members, c_out, r) if pad else None, b, pad, scale), (
            cols,
            weight,
            dilation,
            pad,
        )

    @staticmethod
    def backward(g, saved, grad_x, need_x):
        """As `_Taps.backward`."""
        cols, weight, dilation, pad = saved
        members = g.shape[0]
        c_out, c_in, kernel = weight.shape[0] // members, weight.shape[1], weight.shape[2]
        gv = g[:, :, pad:] if pad else g
        grad_w = torch.bmm(gv, cols.transpose(1, 2)).view(members * c_out, c_in, kernel)
        grad_b = g.sum(2).view(-1)
        if grad_x is None and not need_x:
            return grad_w, grad_b, None
        if kernel == 1:
            w, gcols = weight.view(members, c_out, c_in).transpose(1, 2), g
        else:  # the transposed convolution: grad_x[c, t] = sum over o, j of w[o, c, j] g[o, t + (kernel - 1 - j) d]
            r = g.shape[2]
            gp = torch.nn.functional.pad(g, (0, pad))
            gcols = gp.as_strided((members, c_out, kernel, r), (c_out * (r + pad), r + pad, dilation, 1))
            gcols = gcols.reshape(members, c_out * kernel, r)  # row o*kernel + j' = g[:, o, t + j' d]
            w = weight.view(members, c_out, c_in, kernel).flip(3).transpose(1, 2).reshape(members, c_in, c_out * kernel)
        if grad_x is None:
            return grad_w, grad_b, torch.bmm(w, gcols)
        return grad_w, grad_b, grad_x.baddbmm_(w, gcols)


class _ConvStack(torch.autograd.Function):
    """The whole TCN: x (K, B, T, C_in) -> per-step outputs (K, B, T).

    levels: per temporal block (kernel, dilation, has a downsample); scales: the dropout factors
    (2 per block, each (K, C, B, T)) or None; params: per block the weight-normed weights and
    biases of conv1 and conv2 (K*C, C_in, kernel), (K*C,), then the downsample's (K*C, C_in, 1),
    (K*C,) where present, and last the head's (K, C), (K,). Returns the gradients of all of them,
    and of x only when x requires one.
    """

    @staticmethod
    def forward(ctx, x, levels, scales, *params):
        members, b, t, c_in = x.shape
        keep = any(ctx.needs_input_grad)
        pad = (levels[0][0] - 1) * levels[0][1]
        h = x.new_empty(members, c_in, b, pad + t)
        h[..., :pad].zero_()
        h[..., pad:] = x.permute(0, 3, 1, 2)
        h = h.view(members, c_in, -1)
        saved, i = [], 0
        for level, (kernel, dilation, downsample) in enumerate(levels):
            w1, b1, w2, b2 = params[i : i + 4]
            c = b1.shape[0] // members
            wd, bd = (
                (params[i + 4].view(members, c, -1), params[i + 5].view(members, c, 1)) if downsample else (None, None)
            )
            i += 6 if downsample else 4
            s1, s2 = (None, None) if scales is None else scales[2 * level : 2 * level + 2]
            n = h.shape[2] - pad
            conv1, conv2 = _conv(h.shape[1], kernel, n, members), _conv(c, kernel, n, members)
            h1, saved1 = conv1.forward(h, w1, b1, kernel, dilation, pad, b, s1)
            h2, saved2 = conv2.forward(h1, w2, b2, kernel, dilation, pad, b, s2)
            res = torch.baddbmm(bd, wd, h) if downsample else h
            next_pad = (levels[level + 1][0] - 1) * levels[level + 1][1] if level + 1 < len(levels) else 0
            nxt = x.new_empty(members, c, b * (next_pad + t))
            _zero_pads(nxt, b, next_pad)
            out = _steps(nxt, b, next_pad)
            torch.add(_steps(h2, b, pad), _steps(res, b, pad), out=out)
            out.clamp_min_(0.0)
            if keep:
                saved.append((h, h1, h2, out, wd, s1, s2, pad, conv1, saved1, conv2, saved2))
            h, pad = nxt, next_pad
        wh, bh = params[i], params[i + 1]
        y = torch.baddbmm(bh.view(members, 1, 1), wh.view(members, 1, -1), h)
        if keep:
            ctx.levels, ctx.saved, ctx.last, ctx.head = levels, saved, h, wh
        return y.view(members, b, t)

    @staticmethod
    def backward(ctx, grad_y):
        members, b, t = grad_y.shape
        grad_y = grad_y.contiguous().view(members, 1, b * t)
        last, wh = ctx.last, ctx.head
        grad_wh = torch.bmm(grad_y, last.transpose(1, 2)).view(wh.shape)
        grad_bh = grad_y.sum(2).view(members)
        grad_out = wh.view(members, -1, 1, 1) * grad_y.view(members, 1, b, t)  # (K, C, B, T)
        grads, need_x = [], ctx.needs_input_grad[0]
        for level in reversed(range(len(ctx.levels))):
            downsample = ctx.levels[level][2]
            h, h1, h2, out, wd, s1, s2, pad, conv1, saved1, conv2, saved2 = ctx.saved[level]
            grad_sum = torch.empty_like(h2)  # of h2 + residual, before the block's ReLU
            _zero_pads(grad_sum, b, pad)
            _threshold_backward_into(grad_out, out, 0.0, grad_input=_steps(grad_sum, b, pad))
            grad_h2 = grad_sum
            if s2 is not None:
                grad_h2 = grad_sum.clone()
                _steps(grad_h2, b, pad).mul_(s2)
            g2 = _threshold_backward(grad_h2, h2, 0.0)  # h2 is 0 in padding columns, so is g2
            grad_w2, grad_b2, grad_h1 = conv2.backward(g2, saved2, None, True)
            if s1 is not None:
                _steps(grad_h1, b, pad).mul_(s1)
            g1 = _threshold_backward_into(grad_h1, h1, 0.0, grad_input=grad_h1)  # h1 is 0 in padding columns
            need_input = level > 0 or need_x
            if downsample:
                grad_wd = torch.bmm(grad_sum, h.transpose(1, 2)).view(-1, h.shape[1], 1)
                grad_bd = grad_sum.sum(2).view(-1)
                grad_h = torch.bmm(wd.transpose(1, 2), grad_sum) if need_input else None
                grad_w1, grad_b1, grad_h = conv1.backward(g1, saved1, grad_h, need_input)
                grads = [grad_w1, grad_b1, grad_w2, grad_b2, grad_wd, grad_bd] + grads
            else:
                grad_h = grad_sum if need_input else None  # the residual's gradient, conv1's added to it
                grad_w1, grad_b1, grad_h = conv1.backward(g1, saved1, grad_h, need_input)
                grads = [grad_w1, grad_b1, grad_w2, grad_b2] + grads
            if need_input:
                grad_out = _steps(grad_h, b, pad)
        grad_x = grad_out.permute(0, 2, 3, 1) if need_x else None
        return (grad_x, None, None, *grads, grad_wh, grad_bh)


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
