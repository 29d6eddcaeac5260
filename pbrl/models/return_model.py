"""The selection signal's two homes: a trained return model (`ReturnModel`) or the true return
(`TrueReturn`). The loop calls the same methods on either (`SelectionSignal`); which one a run
uses is chosen in pbrl/models/factory.py.

ReturnModel: K TCN members run as ONE batched net (`TCN(members=K)`: grouped convolutions, one
forward and one backward for all), their Adam optimizer and the preference buffer. Each training
step draws a minibatch per member from the buffer (uniform with replacement: each member's own
bootstrap draw) and takes one Adam step on the sum of the members' mean Bradley-Terry losses, so
each member gets exactly the gradient of its own loss. Selection uses the members' mean predicted
return. With K = 1 the numbers are those of the single TCN before the ensemble existed.

The net's parameters live in one flat tensor (each module parameter a view into it, each gradient
a view into one flat gradient), so that an Adam step is one update of one tensor: the same numbers,
bit for bit, as torch's Adam over the separate tensors, at a fraction of its per-tensor cost.
Checkpoints keep torch's per-parameter optimizer state (`state_dict`), as before.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np
import torch

from pbrl import rng as rngs
from pbrl.config import RunConfig
from pbrl.evolution.rollout import Episodes
from pbrl.models import bradley_terry as bt
from pbrl.models import model_input
from pbrl.models.buffer import PreferenceBuffer
from pbrl.models.rank_math import correct
from pbrl.models.tcn import TCN, TCNSpec, parameter_count


class NonFiniteError(RuntimeError):
    """A loss or prediction became NaN or infinite."""


@dataclass
class Prediction:
    """What the GA selects on for N episodes."""

    signal: np.ndarray  # (N,) float64: the mean predicted return, or the true return
    predicted: np.ndarray  # (N,) float64: the mean predicted return; NaN without a model
    members: np.ndarray | None  # (K, N) float64: each member's predicted return; None without a model
    features: (
        np.ndarray | None
    )  # (N, T', C) float32: the model's input (`pbrl.models.model_input`); None without a model
    lengths: np.ndarray | None = (
        None  # (N,) int64: each episode's input length (T' for full episodes); None without a model
    )


class SelectionSignal(Protocol):
    """What the GA selects on, and (when `learns`) what learns from the teacher's answers.

    The learning side (`train_round`, `add` for pairs, `add_rankings` for rankings) exists only
    where `learns` is true; the feedback gatherer (pbrl/feedback/gather.py) is its only caller."""

    learns: bool
    members: int  # ensemble members (0 without a model)
    net: torch.nn.Module | None  # the TCN (pbrl.models.tcn), None without a model

    def predict(self, eps: Episodes, generation: int) -> Prediction: ...
    def snapshot(self) -> dict: ...
    def restore_snapshot(self, snap: dict) -> None: ...
    def state_dict(self) -> dict | None: ...
    def load_state_dict(self, state: dict | None) -> None: ...
    def metadata(self) -> dict[str, str]: ...


class TrueReturn:
    """The true-return conditions (true_return, no_memory): the signal is the true return, nothing learns."""

    learns = False
    members = 0
    net = None

    def predict(self, eps: Episodes, generation: int) -> Prediction:
        return Prediction(eps.returns, np.full(eps.returns.shape[0], math.nan), None, None)

    def snapshot(self) -> dict:
        return {}

    def restore_snapshot(self, snap: dict) -> None:
        pass

    def state_dict(self) -> None:
        return None

    def load_state_dict(self, state: None) -> None:
        pass

    def metadata(self) -> dict[str, str]:
        return {
            "model_params": "",
            "receptive_field": "",
            "receptive_field_table1": "",
            "ensemble": "",
            "model_input": "",
        }


class ReturnModel:
    """K return models as one batched TCN, its optimizer and its preference buffer."""

    learns = True

    def __init__(self, cfg: RunConfig, obs_dim: int, act_dim: int, steps: int, rng: dict[str, np.random.Generator]):
        m = cfg.model_spec
        self.spec = TCNSpec(obs_dim + act_dim, m.channels, m.levels, m.kernel_size)
        self.members = cfg.model.ensemble
        self.batch_size = cfg.train.batch_size
        self.label_noise = cfg.train.label_noise
        self.dropout = cfg.model.dropout  # the train/eval mode matters to dropout only
        self.input = cfg.model.input  # which observation each action is paired with (pbrl.models.model_input)
        self.net = TCN(
            self.spec,
            generator=rngs.torch_generator(rng["model_init"]),
            init=cfg.model.init,
            dropout=cfg.model.dropout,
            dropout_generator=rngs.torch_generator(rng["dropout"]),
            members=self.members,
        )
        self.net.eval()  # dropout (if any) only inside training rounds
        self._params, self._shapes = _flatten_parameters(self.net)
        self.optimizer = torch.optim.Adam([self._params], lr=cfg.train.lr, foreach=False)  # one tensor: nothing to fuse
        self.buffer = PreferenceBuffer(model_input.steps(self.input, steps), self.spec.in_channels)

    # -- selection ---------------------------------------------------------------------------
    def predict(self, eps: Episodes, generation: int) -> Prediction:
        """N episodes -> the members' mean predicted return (N,) and each member's (K, N)."""
        features, lengths = model_input.of_episodes(self.input, eps)
        x = torch.from_numpy(features)
        mask = None if (lengths == x.shape[1]).all() else torch.from_numpy(lengths)  # padded steps masked
        with torch.no_grad():
            members = self.net.predict_member_returns(x.expand(self.members, *x.shape), mask).double().numpy()
        if not np.isfinite(members).all():
            raise NonFiniteError(f"non-finite predicted return in generation {generation}, round {generation}")
        mean = members[0] if self.members == 1 else members.mean(axis=0)
        return Prediction(mean, mean, members, features, lengths)

    # -- learning ----------------------------------------------------------------------------
    def add(
        self,
        x_a: np.ndarray,
        x_b: np.ndarray,
        targets: np.ndarray,
        len_a: np.ndarray | None = None,
        len_b: np.ndarray | None = None,
    ) -> None:
        """x_a, x_b (n, T', C) model inputs; targets (n,) in {0, 0.5, 1}; len_a, len_b (n,) the inputs' real lengths (None: T')."""
        self.buffer.add(x_a, x_b, targets, len_a, len_b)

    def train_round(self, steps: int, rng: np.random.Generator, generation: int) -> tuple[np.ndarray, np.ndarray]:
        """`steps` Adam steps, each on one bootstrap minibatch per member; the losses and training
        accuracies (steps,), each the mean over members."""
        losses, accuracies = [], []
        k, batch = self.members, self.batch_size
        if self.dropout:
            self.net.train()
        for _ in range(steps):
            items, labels, lengths = self.buffer.sample_with_lengths(
                rng, (k, batch)
            )  # (K, B, Q, T, C), (K, B, ...), (K, B, Q)
            q = items.shape[2]
            lengths = lengths.flatten(1, 2) if self.buffer.variable else None  # padded steps masked
            returns = self.net.predict_member_returns(items.flatten(1, 2), lengths).view(
                k, batch, q
            )  # all episodes in one forward
            loss = self._loss(returns, labels)
            if not torch.isfinite(loss):
                raise NonFiniteError(f"non-finite training loss in generation {generation}, round {generation}")
            self._step(loss)
            with torch.no_grad():
                accuracies.append(nanmean(self._hits(returns, labels)))
            losses.append(float(loss.detach()) / k)
        if self.dropout:
            self.net.eval()
        return np.array(losses), np.array(accuracies)

    def _loss(self, returns: torch.Tensor, targets: torch.Tensor) -> torch.Tensor:
        """Sum over members of each member's mean loss; returns (K, B, 2), targets (K, B)."""
        g_a, g_b = returns.unbind(2)
        if self.members == 1 and self.label_noise == 0.0:
            return bt.loss(g_a[0], g_b[0], targets[0])  # the single model's exact numbers
        return bt.member_losses(g_a, g_b, targets, self.label_noise).sum()

    def _hits(self, returns: torch.Tensor, targets: torch.Tensor) -> np.ndarray:
        """Training hits (rank_math.correct: 1, 0, 0.5 at p = 0.5, NaN for ties) of a minibatch; returns (K, B, 2)."""
        g_a, g_b = returns.unbind(2)
        return correct(bt.prob_first(g_a, g_b).double().numpy(), targets.numpy())

    def _step(self, loss: torch.Tensor) -> None:
        self._params.grad.zero_()  # every parameter's .grad is a view into it
        loss.backward()
        self.optimizer.step()

    # -- state -------------------------------------------------------------------------------
    def snapshot(self) -> dict:
        """A cheap copy of the state at a generation boundary: the flat parameters and optimizer
        state cloned (a handful of tensors; deepcopy of a state dict costs ~10x more)."""
        return {
            "params": self._params.detach().clone(),
            "optimizer": clone_optimizer_state(self.optimizer.state_dict()),
            "buffer_size": self.buffer.size,
            "dropout_rng": self.net.dropout_generator.get_state(),
        }

    def restore_snapshot(self, snap: dict) -> None:
        with torch.no_grad():
            self._params.copy_(snap["params"])
        self.optimizer.load_state_dict(snap["optimizer"])
        self.buffer.size = snap["buffer_size"]
        self.net.dropout_generator.set_state(snap["dropout_rng"])

    def state_dict(self) -> dict:
        """The model's state dict, its dropout generator, torch's per-parameter Adam state (the
        checkpoint format of before the flat parameters) and the buffer."""
        return {
            "model": {k: v.clone() for k, v in self.net.state_dict().items()},
            "dropout_rng": self.net.dropout_generator.get_state(),
            "optimizer": _split_optimizer_state(self.optimizer.state_dict(), self._shapes),
            "buffer": self.buffer.state_dict(),
        }

    def load_state_dict(self, state: dict) -> None:
        self.net.load_state_dict(state["model"])
        self.net.dropout_generator.set_state(state["dropout_rng"])
        self.optimizer.load_state_dict(_join_optimizer_state(state["optimizer"], self.optimizer.param_groups[0]))
        self.buffer.load_state_dict(state["buffer"])

    def metadata(self) -> dict[str, str]:
        return {
            "model_params": str(parameter_count(self.net) // self.members),  # one member's
            "receptive_field": str(self.spec.receptive_field),
            "receptive_field_table1": str(self.spec.receptive_field_table1),
            "ensemble": str(self.members),
            "model_input": self.input,
        }


def _flatten_parameters(net: torch.nn.Module) -> tuple[torch.nn.Parameter, list[torch.Size]]:
    """Move the net's parameters into one flat tensor (N,): each parameter becomes a view into it,
    and its .grad a view into one flat gradient (N,), the returned Parameter's .grad. Autograd then
    adds every gradient into place; the caller zeroes the flat gradient, never sets it to None."""
    params = list(net.parameters())
    flat = torch.cat([p.detach().reshape(-1) for p in params])
    grad = torch.zeros_like(flat)
    offset = 0
    for p in params:
        n = p.numel()
        p.data = flat[offset : offset + n].view_as(p)
        p.grad = grad[offset : offset + n].view_as(p)
        offset += n
    flat = torch.nn.Parameter(flat)  # the same storage
    flat.grad = grad
    return flat, [p.shape for p in params]


def _split_optimizer_state(state: dict, shapes: list[torch.Size]) -> dict:
    """Adam's state over the flat tensor -> torch's state over the separate parameters (the same
    numbers: Adam is elementwise, and every parameter took the same steps)."""
    group = {**state["param_groups"][0], "params": list(range(len(shapes)))}
    flat = state["state"].get(0)
    if flat is None:  # no step taken yet
        return {"state": {}, "param_groups": [group]}
    out, offset = {}, 0
    for i, shape in enumerate(shapes):
        n = math.prod(shape)
        out[i] = {k: v.clone() if k == "step" else v[offset : offset + n].view(shape).clone() for k, v in flat.items()}
        offset += n
    return {"state": out, "param_groups": [group]}


def _join_optimizer_state(state: dict, current_group: dict) -> dict:
    """The inverse of `_split_optimizer_state`, for `load_state_dict`; a flat state passes through.
    The implementation flags (foreach, fused) stay the current optimizer's, whatever wrote the state."""
    group = {**state["param_groups"][0], "params": [0]}
    for key in ("foreach", "fused"):
        group[key] = current_group[key]
    per = state["state"]
    if len(per) <= 1 and len(state["param_groups"][0]["params"]) == 1:
        return {"state": dict(per), "param_groups": [group]}
    if not per:
        return {"state": {}, "param_groups": [group]}
    keys = per[0].keys()
    joined = {
        k: per[0][k].clone() if k == "step" else torch.cat([per[i][k].reshape(-1) for i in range(len(per))])
        for k in keys
    }
    return {"state": {0: joined}, "param_groups": [group]}


def clone_optimizer_state(state: dict) -> dict:
    """A copy of an optimizer's state dict: its tensors cloned, its param groups deep-copied."""
    return {
        "state": {
            i: {k: v.clone() if torch.is_tensor(v) else v for k, v in s.items()} for i, s in state["state"].items()
        },
        "param_groups": copy.deepcopy(state["param_groups"]),
    }


def nanmean(x) -> float:
    """The mean of the finite values; NaN when there are none (without numpy's empty-slice warning)."""
    x = np.asarray(x, dtype=np.float64)
    return float(np.nanmean(x)) if np.isfinite(x).any() else math.nan
