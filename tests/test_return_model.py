"""The ensemble: K members as one batched net equal K separate TCNs run one by one; the noise-aware loss."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from helpers import compose_run

from pbrl import rng as rngs
from pbrl.models import bradley_terry as bt
from pbrl.models.return_model import ReturnModel
from pbrl.models.tcn import TCN, TCNSpec


def _sig(x):
    return 1 / (1 + math.exp(-x))


def test_noise_aware_loss_by_hand():
    g_a, g_b, y = torch.tensor([[1.0, 0.0, -2.0]]), torch.tensor([[0.0, 0.0, 1.0]]), torch.tensor([[1.0, 0.5, 0.0]])
    eps = 0.2
    p = [eps / 2 + (1 - eps) * _sig(d) for d in (1.0, 0.0, -3.0)]  # P(a > b) = eps/2 + (1 - eps) sigmoid(d)
    by_hand = -(math.log(p[0]) + (0.5 * math.log(p[1]) + 0.5 * math.log(1 - p[1])) + math.log(1 - p[2])) / 3
    assert bt.member_losses(g_a, g_b, y, eps).item() == pytest.approx(by_hand, rel=1e-6)
    plain = -(math.log(_sig(1.0)) + math.log(0.5) + math.log(1 - _sig(-3.0))) / 3
    assert bt.member_losses(g_a, g_b, y, 0.0).item() == pytest.approx(plain, rel=1e-6)
    # a sure, wrong prediction costs at most -log(eps / 2) with noise, unboundedly without
    far = bt.member_losses(torch.tensor([[100.0]]), torch.tensor([[0.0]]), torch.tensor([[0.0]]), eps).item()
    assert far == pytest.approx(-math.log(eps / 2), rel=1e-6)


def test_members_are_k_separate_tcns():
    spec, k = TCNSpec(3, 5, 2, 3), 3
    ens = TCN(spec, torch.Generator().manual_seed(4), init="cited_code", members=k)
    gen = torch.Generator().manual_seed(4)  # the same stream, drawn member after member
    alone = [TCN(spec, gen, init="cited_code") for _ in range(k)]
    x = torch.randn(k, 6, 11, 3, generator=torch.Generator().manual_seed(0))  # each member its own inputs
    want = torch.stack([net(x[m]) for m, net in enumerate(alone)])
    torch.testing.assert_close(ens.forward_members(x), want, rtol=1e-5, atol=1e-7)
    for name, p in ens.state_dict().items():  # member m's parameters are rows m*C .. (m+1)*C - 1
        torch.testing.assert_close(p, torch.cat([net.state_dict()[name] for net in alone]))


def test_training_the_ensemble_equals_training_k_models_one_by_one():
    """Each step: one bootstrap minibatch per member, one Adam step on the sum of the members'
    losses; the same as K nets, each with its own Adam, stepped on its own minibatch.

    Compared: the gradients of the first step (to float rounding) and every step's loss. Not the
    parameters after several steps: the head bias (and partly the conv biases) cancel in
    G_a - G_b, so their true gradient is 0 and Adam, dividing by sqrt(v), turns the rounding
    noise there into full steps of size lr, differently in the grouped and the single nets."""
    k, steps = 3, 6
    cfg = compose_run(
        [f"model.ensemble={k}", "train.label_noise=0.1", "task.return_model.channels=3", "model.input=obs_action"]
    )
    data = np.random.default_rng(1)
    x_a, x_b = data.normal(size=(2, 20, 7, 2)).astype(np.float32)
    y = data.choice([0.0, 0.5, 1.0], size=20).astype(np.float32)
    xs, ys = torch.from_numpy(np.stack([x_a, x_b], axis=1)), torch.from_numpy(y)
    for n_steps in (1, steps):
        model = ReturnModel(cfg, 1, 1, 7, rngs.streams(5))
        model.add(x_a, x_b, y)
        losses, _ = model.train_round(n_steps, np.random.default_rng(9), 0)
        gen = rngs.torch_generator(rngs.streams(5)["model_init"])  # K separate nets from the same init stream
        nets = [TCN(model.spec, gen) for _ in range(k)]
        opts = [torch.optim.Adam(n.parameters(), lr=cfg.train.lr) for n in nets]
        idx_rng, want = np.random.default_rng(9), []
        for _ in range(n_steps):
            idx = torch.from_numpy(idx_rng.integers(0, 20, size=(k, cfg.train.batch_size)))  # member m: row m
            step = []
            for m, (net, opt) in enumerate(zip(nets, opts)):
                g = net.predict_returns(xs[idx[m]].flatten(0, 1)).view(-1, 2)
                p = 0.05 + 0.9 * torch.sigmoid(g[:, 0] - g[:, 1])  # the noise-aware probability, written out
                loss = -(ys[idx[m]] * torch.log(p) + (1 - ys[idx[m]]) * torch.log(1 - p)).mean()
                opt.zero_grad()
                loss.backward()
                opt.step()
                step.append(loss.item())
            want.append(np.mean(step))
        np.testing.assert_allclose(losses, want, rtol=1e-4)  # the logged loss: the mean over members
        if n_steps == 1:
            for name, p in model.net.named_parameters():
                q = torch.cat([dict(n.named_parameters())[name].grad for n in nets])
                torch.testing.assert_close(p.grad, q, rtol=1e-4, atol=1e-6)

    feats = data.normal(size=(9, 7, 2)).astype(np.float32)

    class Eps:  # what model_input.of_episodes reads; obs_action pairs (O_t, A_t) as the features' two channels
        lengths = np.full(9, 7)
        obs, actions, final_obs = feats[..., :1], feats[..., 1:], None

    pred = model.predict(Eps(), 0)
    nets = [TCN(model.spec) for _ in range(k)]
    for m, net in enumerate(nets):  # member m's rows of every parameter, as a lone TCN
        net.load_state_dict(
            {name: p[m * p.shape[0] // k : (m + 1) * p.shape[0] // k] for name, p in model.net.state_dict().items()}
        )
    with torch.no_grad():
        each = torch.stack([net.predict_returns(torch.from_numpy(feats)) for net in nets]).double().numpy()
    np.testing.assert_allclose(pred.members, each, rtol=1e-5, atol=1e-7)
    np.testing.assert_allclose(pred.signal, each.mean(axis=0), rtol=1e-5, atol=1e-7)  # selection: the members' mean
