"""Return models that learn from richer answers than pairs: the ReturnModel of pbrl/models/return_model.py
(the same net, ensemble, Adam and bootstrap minibatches) with another buffer and loss.

RankingModel (query.k = K > 2): the buffer holds K episodes per answered ranking with their ranks
(K,) (pbrl/feedback/ranking.py); the loss is the ranking's Plackett-Luce negative log-likelihood
(train.ranking_loss=plackett_luce) or the sum of its implied pairs' Bradley-Terry losses
(pairwise), mean over a member's minibatch of B rankings, summed over members. Training accuracy:
over the implied pairs.

GradedModel (teacher.grades, pairs): the buffer holds each pair's signed grade; the loss is the
ordinal model's negative log-likelihood (pbrl/models/ordinal.py), whose cutpoints (members, G) are
learned with their own Adam (the run's lr; Adam is per element, so this is one Adam over both).
"""

from __future__ import annotations

import numpy as np
import torch

from pbrl.config import RunConfig
from pbrl.models import bradley_terry as bt
from pbrl.models import ordinal
from pbrl.models import plackett_luce as pl
from pbrl.models.buffer import EpisodeBuffer
from pbrl.models.rank_math import correct, pair_hits
from pbrl.models.return_model import ReturnModel, clone_optimizer_state


def signed(targets: np.ndarray, grades: np.ndarray) -> np.ndarray:
    """Bradley-Terry targets (n,) in {1, 0, 0.5} and grades (n,) -> signed grades (n,) int64."""
    t, g = np.asarray(targets), np.asarray(grades, dtype=np.int64)
    return np.where(t == 1.0, g, np.where(t == 0.0, -g, 0)).astype(np.int64)


class RankingModel(ReturnModel):
    def __init__(self, cfg: RunConfig, obs_dim: int, act_dim: int, steps: int, rng: dict[str, np.random.Generator]):
        super().__init__(cfg, obs_dim, act_dim, steps, rng)
        self.k = cfg.query.k
        self.ranking_loss = pl.pairwise_loss if cfg.train.ranking_loss == "pairwise" else pl.loss
        self.buffer = EpisodeBuffer(self.buffer.steps, self.spec.in_channels, self.k, (self.k,), torch.int64)

    def add_rankings(self, x: np.ndarray, ranks: np.ndarray, lengths: np.ndarray | None = None) -> None:
        """x (n, K, T, C) model inputs; ranks (n, K); lengths (n, K) real steps (None: T)."""
        self.buffer.add_items(x, ranks, lengths)

    def _loss(self, returns: torch.Tensor, ranks: torch.Tensor) -> torch.Tensor:
        """returns, ranks (members, B, K) -> the sum over members of their minibatch's mean loss."""
        return self.ranking_loss(returns, ranks).mean(dim=-1).sum()

    def _hits(self, returns: torch.Tensor, ranks: torch.Tensor) -> np.ndarray:
        return pair_hits(returns.double().numpy(), ranks.numpy())


class GradedModel(ReturnModel):
    def __init__(self, cfg: RunConfig, obs_dim: int, act_dim: int, steps: int, rng: dict[str, np.random.Generator]):
        super().__init__(cfg, obs_dim, act_dim, steps, rng)
        self.buffer = EpisodeBuffer(self.buffer.steps, self.spec.in_channels, 2, (), torch.int64)
        self.raw_cutpoints = torch.nn.Parameter(ordinal.initial_raw(self.members, len(cfg.teacher.grades)))
        self.cut_optimizer = torch.optim.Adam([self.raw_cutpoints], lr=cfg.train.lr, foreach=False)

    def add(
        self,
        x_a: np.ndarray,
        x_b: np.ndarray,
        targets: np.ndarray,
        len_a: np.ndarray | None = None,
        len_b: np.ndarray | None = None,
        grades: np.ndarray | None = None,
    ) -> None:
        """As ReturnModel.add, with each pair's grade (n,) (0 for a tie)."""
        n, steps = len(targets), self.buffer.steps
        lengths = np.stack(
            [np.full(n, steps, dtype=np.int64) if v is None else np.asarray(v, dtype=np.int64) for v in (len_a, len_b)],
            axis=1,
        )
        self.buffer.add_items(
            np.stack([x_a, x_b], axis=1).reshape(n, 2, *x_a.shape[1:]), signed(targets, grades), lengths
        )

    def _loss(self, returns: torch.Tensor, signed: torch.Tensor) -> torch.Tensor:
        g_a, g_b = returns.unbind(2)
        tau = ordinal.cutpoints(self.raw_cutpoints)  # (members, G)
        return -ordinal.log_prob(g_a - g_b, signed, tau).mean(dim=-1).sum()

    def _hits(self, returns: torch.Tensor, signed: torch.Tensor) -> np.ndarray:
        g_a, g_b = returns.unbind(2)
        target = np.sign(signed.numpy()) * 0.5 + 0.5  # 1 first, 0 second, 0.5 equal
        return correct(bt.prob_first(g_a, g_b).double().numpy(), target)

    def _step(self, loss: torch.Tensor) -> None:
        self.raw_cutpoints.grad = None
        super()._step(loss)
        self.cut_optimizer.step()

    def cutpoints(self) -> np.ndarray:
        """(members, G) the learned cutpoints tau."""
        with torch.no_grad():
            return ordinal.cutpoints(self.raw_cutpoints).double().numpy()

    # The cutpoints and their Adam join the model's snapshots (generation boundaries) and checkpoints.
    def _cut_state(self) -> dict:
        return {
            "cutpoints": self.raw_cutpoints.detach().clone(),
            "cut_optimizer": clone_optimizer_state(self.cut_optimizer.state_dict()),
        }

    def _load_cut_state(self, state: dict) -> None:
        with torch.no_grad():
            self.raw_cutpoints.copy_(state["cutpoints"])
        self.cut_optimizer.load_state_dict(state["cut_optimizer"])

    def snapshot(self) -> dict:
        return {**super().snapshot(), **self._cut_state()}

    def restore_snapshot(self, snap: dict) -> None:
        super().restore_snapshot(snap)
        self._load_cut_state(snap)

    def state_dict(self) -> dict:
        return {**super().state_dict(), **self._cut_state()}

    def load_state_dict(self, state: dict) -> None:
        super().load_state_dict(state)
        self._load_cut_state(state)
