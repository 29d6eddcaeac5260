"""The selection signal's two homes: a trained return model (`ReturnModel`) or the true return
(`TrueReturn`). The loop calls the same methods on either.

ReturnModel: K TCN members run as ONE batched net (`TCN(members=K)`: grouped convolutions, one
forward and one backward for all), their Adam optimizer and the preference buffer. Each training
step draws a minibatch per member from the buffer (uniform with replacement: each member's own
bootstrap draw) and takes one Adam step on the sum of the members' mean Bradley-Terry losses, so
each member gets exactly the gradient of its own loss. Selection uses the members' mean predicted
return. With K = 1 the numbers are those of the single TCN before the ensemble existed.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass

import numpy as np
import torch

from pbrl import rng as rngs
from pbrl.config import RunConfig
from pbrl.models import bradley_terry as bt
from pbrl.models.tcn import TCN, TCNSpec, parameter_count
from pbrl.preferences import PreferenceBuffer
from pbrl.rollout import Episodes


class NonFiniteError(RuntimeError):
    """A loss or prediction became NaN or infinite."""


@dataclass
class Prediction:
    """What the GA selects on for N episodes."""

    signal: np.ndarray  # (N,) float64: the mean predicted return, or the true return
    predicted: np.ndarray  # (N,) float64: the mean predicted return; NaN without a model
    members: np.ndarray | None  # (K, N) float64: each member's predicted return; None without a model
    features: np.ndarray | None  # (N, T, C) float32: the model's input; None without a model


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
        return {"model_params": "", "receptive_field": "", "receptive_field_table1": "", "ensemble": ""}


class ReturnModel:
    """K return models as one batched TCN, its optimizer and its preference buffer."""

    learns = True

    def __init__(self, cfg: RunConfig, obs_dim: int, act_dim: int, steps: int, rng: dict[str, np.random.Generator]):
        m = cfg.model_spec
        self.spec = TCNSpec(obs_dim + act_dim, m.channels, m.levels, m.kernel_size)
        self.members = cfg.model.ensemble
        self.batch_size = cfg.train.batch_size
        self.label_noise = cfg.train.label_noise
        self.net = TCN(
            self.spec, generator=rngs.torch_generator(rng["model_init"]), init=cfg.model.init, dropout=cfg.model.dropout,
            dropout_generator=rngs.torch_generator(rng["dropout"]), members=self.members,
        )  # fmt: skip
        self.net.eval()  # dropout (if any) only inside training rounds
        self.optimizer = torch.optim.Adam(self.net.parameters(), lr=cfg.train.lr, foreach=True)  # same numbers, less overhead
        self.buffer = PreferenceBuffer(steps, self.spec.in_channels)

    # -- selection ---------------------------------------------------------------------------
    def predict(self, eps: Episodes, generation: int) -> Prediction:
        """N episodes -> the members' mean predicted return (N,) and each member's (K, N)."""
        features = eps.features()
        x = torch.from_numpy(features)
        lengths = None if (eps.lengths == x.shape[1]).all() else torch.from_numpy(eps.lengths)  # padded steps masked
        with torch.no_grad():
            members = self.net.predict_member_returns(x.expand(self.members, *x.shape), lengths).double().numpy()
        if not np.isfinite(members).all():
            raise NonFiniteError(f"non-finite predicted return in generation {generation}, round {generation}")
        mean = members[0] if self.members == 1 else members.mean(axis=0)
        return Prediction(mean, mean, members, features)

    # -- learning ----------------------------------------------------------------------------
    def add(self, x_a: np.ndarray, x_b: np.ndarray, targets: np.ndarray,
            len_a: np.ndarray | None = None, len_b: np.ndarray | None = None) -> None:  # fmt: skip
        """x_a, x_b (n, T, C); targets (n,) in {0, 0.5, 1}; len_a, len_b (n,) the episodes' real steps (None: T)."""
        self.buffer.add(x_a, x_b, targets, len_a, len_b)

    def train_round(self, steps: int, rng: np.random.Generator, generation: int) -> tuple[np.ndarray, np.ndarray]:
        """`steps` Adam steps, each on one bootstrap minibatch per member; the losses and training
        accuracies (steps,), each the mean over members."""
        losses, accuracies = [], []
        k, batch = self.members, self.batch_size
        self.net.train()
        for _ in range(steps):
            pairs, targets, lengths = self.buffer.sample_with_lengths(rng, (k, batch))  # (K, B, 2, T, C), (K, B), (K, B, 2)
            lengths = lengths.flatten(1, 2) if self.buffer.variable else None  # padded steps masked
            returns = self.net.predict_member_returns(pairs.flatten(1, 2), lengths).view(k, batch, 2)  # both sides in one forward
            loss = self._loss(returns[..., 0], returns[..., 1], targets)
            if not torch.isfinite(loss):
                raise NonFiniteError(f"non-finite training loss in generation {generation}, round {generation}")
            self.optimizer.zero_grad()
            loss.backward()
            self.optimizer.step()
            with torch.no_grad():
                p = bt.prob_first(returns[..., 0], returns[..., 1]).double().numpy()
            losses.append(float(loss.detach()) / k)
            accuracies.append(nanmean(bt.correct(p, targets.numpy())))
        self.net.eval()
        return np.array(losses), np.array(accuracies)

    def _loss(self, g_a: torch.Tensor, g_b: torch.Tensor, targets: torch.Tensor) -> torch.Tensor:
        """Sum over members of each member's mean loss; g_a, g_b, targets (K, B)."""
        if self.members == 1 and self.label_noise == 0.0:
            return bt.loss(g_a[0], g_b[0], targets[0])  # the single model's exact numbers
        return bt.member_losses(g_a, g_b, targets, self.label_noise).sum()

    # -- state -------------------------------------------------------------------------------
    def snapshot(self) -> dict:
        """A cheap copy of the state at a generation boundary (tensors cloned: deepcopy of a state
        dict costs ~10x more, Python-level work per tensor)."""
        return {
            "model": {k: v.clone() for k, v in self.net.state_dict().items()},
            "optimizer": _clone_optimizer_state(self.optimizer.state_dict()),
            "buffer_size": self.buffer.size,
            "dropout_rng": self.net.dropout_generator.get_state(),
        }

    def restore_snapshot(self, snap: dict) -> None:
        self.net.load_state_dict(snap["model"])
        self.optimizer.load_state_dict(snap["optimizer"])
        self.buffer.size = snap["buffer_size"]
        self.net.dropout_generator.set_state(snap["dropout_rng"])

    def state_dict(self) -> dict:
        return {
            "model": self.net.state_dict(),
            "dropout_rng": self.net.dropout_generator.get_state(),
            "optimizer": self.optimizer.state_dict(),
            "buffer": self.buffer.state_dict(),
        }

    def load_state_dict(self, state: dict) -> None:
        self.net.load_state_dict(state["model"])
        self.net.dropout_generator.set_state(state["dropout_rng"])
        self.optimizer.load_state_dict(state["optimizer"])
        self.buffer.load_state_dict(state["buffer"])

    def metadata(self) -> dict[str, str]:
        return {
            "model_params": str(parameter_count(self.net) // self.members),  # one member's
            "receptive_field": str(self.spec.receptive_field),
            "receptive_field_table1": str(self.spec.receptive_field_table1),
            "ensemble": str(self.members),
        }


def make(cfg: RunConfig, obs_dim: int, act_dim: int, steps: int, rng: dict[str, np.random.Generator]) -> ReturnModel | TrueReturn:
    """The condition's signal: a ReturnModel when it selects on a model, else TrueReturn."""
    return TrueReturn() if cfg.model_spec is None else ReturnModel(cfg, obs_dim, act_dim, steps, rng)


def _clone_optimizer_state(state: dict) -> dict:
    return {
        "state": {i: {k: v.clone() if torch.is_tensor(v) else v for k, v in s.items()} for i, s in state["state"].items()},
        "param_groups": copy.deepcopy(state["param_groups"]),
    }


def nanmean(x) -> float:
    """The mean of the finite values; NaN when there are none (without numpy's empty-slice warning)."""
    x = np.asarray(x, dtype=np.float64)
    return float(np.nanmean(x)) if np.isfinite(x).any() else math.nan
