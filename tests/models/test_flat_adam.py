"""ReturnModel's Adam on one flat parameter tensor against torch's Adam on the separate parameters.

Adam is elementwise, so the flat update must give the very same numbers, bit for bit, as torch's
own Adam (foreach, the configuration before the flat tensor) over the net's parameters; the
checkpointed optimizer state must be torch's per-parameter state, loadable by that plain Adam and
resumable from, and an old per-parameter state must load into the flat optimizer.
"""

from __future__ import annotations

import numpy as np
import pytest
import torch
from helpers import compose_run

from pbrl import rng as rngs
from pbrl.models import bradley_terry as bt
from pbrl.models.rank_math import correct
from pbrl.models.return_model import ReturnModel, nanmean
from pbrl.models.tcn import TCN

STEPS = 7  # Copy Memory: obs 1 + act 1 -> in_channels 2


def _model(seed: int = 5) -> ReturnModel:
    cfg = compose_run(["task.return_model.channels=3"])
    model = ReturnModel(cfg, 1, 1, STEPS, rngs.streams(seed))
    data = np.random.default_rng(1)
    x_a, x_b = data.normal(size=(2, 20, STEPS + 1, 2)).astype(np.float32)  # model.input=paper: T + 1 rows
    model.add(x_a, x_b, data.choice([0.0, 0.5, 1.0], size=20).astype(np.float32))
    return model


def _plain_copy(model: ReturnModel) -> tuple[TCN, torch.optim.Adam]:
    net = TCN(model.spec)
    net.load_state_dict(model.net.state_dict())
    return net, torch.optim.Adam(net.parameters(), lr=model.optimizer.param_groups[0]["lr"], foreach=True)


def _plain_step(model: ReturnModel, net: TCN, opt: torch.optim.Adam, rng: np.random.Generator) -> tuple[float, float]:
    """One step as train_round took it before the flat tensor; its loss and training accuracy."""
    pairs, targets, _ = model.buffer.sample_with_lengths(rng, (1, model.batch_size))  # the draws train_round makes
    net.train()
    g = net.predict_member_returns(pairs.flatten(1, 2)).view(1, -1, 2)
    loss = bt.loss(g[0, :, 0], g[0, :, 1], targets[0])
    opt.zero_grad()
    loss.backward()
    opt.step()
    p = torch.sigmoid(g[0, :, 0] - g[0, :, 1]).detach().double().numpy()
    return float(loss.detach()), nanmean(correct(p, targets[0].numpy()))


def _params(net: torch.nn.Module) -> dict[str, torch.Tensor]:
    return {k: v.detach().clone() for k, v in net.state_dict().items()}


def _assert_equal(a: dict, b: dict) -> None:
    assert a.keys() == b.keys()
    for k in a:
        assert torch.equal(a[k], b[k]), k


def test_flat_adam_equals_torch_adam_on_the_separate_parameters_bit_for_bit():
    model = _model()
    net, opt = _plain_copy(model)
    rng_a, rng_b = np.random.default_rng(9), np.random.default_rng(9)
    for steps in (1, 4):
        losses, accuracies = model.train_round(steps, rng_a, 0)
        want = np.array([_plain_step(model, net, opt, rng_b) for _ in range(steps)])
        _assert_equal(_params(model.net), _params(net))
        np.testing.assert_array_equal(losses, want[:, 0])
        np.testing.assert_array_equal(accuracies, want[:, 1])  # each step's accuracy over its non-tie pairs
    for name, p in model.net.named_parameters():  # the gradients are there, where torch puts them
        torch.testing.assert_close(p.grad, dict(net.named_parameters())[name].grad, rtol=0, atol=0)


def test_checkpointed_optimizer_state_is_torch_per_parameter_state():
    model = _model()
    model.train_round(3, np.random.default_rng(9), 0)
    state = model.state_dict()
    opt_state = state["optimizer"]
    shapes = [p.shape for p in model.net.parameters()]
    assert opt_state["param_groups"][0]["params"] == list(range(len(shapes)))
    assert [opt_state["state"][i]["exp_avg"].shape for i in range(len(shapes))] == shapes
    # a plain Adam over the separate parameters takes it and steps exactly as the model does
    net, opt = _plain_copy(model)
    opt.load_state_dict(opt_state)
    model.train_round(2, np.random.default_rng(4), 0)
    rng = np.random.default_rng(4)
    for _ in range(2):
        _plain_step(model, net, opt, rng)
    _assert_equal(_params(model.net), _params(net))


@pytest.mark.slow
def test_resume_from_state_dict_and_from_an_old_per_parameter_state():
    straight = _model()
    straight.train_round(3, np.random.default_rng(9), 0)
    state = straight.state_dict()
    straight.train_round(4, np.random.default_rng(2), 1)

    resumed = _model(seed=6)  # another init: everything must come from the state
    resumed.load_state_dict(state)
    resumed.train_round(4, np.random.default_rng(2), 1)
    _assert_equal(_params(resumed.net), _params(straight.net))

    # the same state as torch's Adam over the separate parameters writes it (checkpoints of before)
    net, opt = _plain_copy(_model())
    old = _model()
    rng = np.random.default_rng(9)
    for _ in range(3):
        _plain_step(old, net, opt, rng)
    old_state = {**state, "model": net.state_dict(), "optimizer": opt.state_dict()}
    from_old = _model(seed=6)
    from_old.load_state_dict(old_state)
    assert from_old.optimizer.param_groups[0]["foreach"] is False  # the flat optimizer keeps its own implementation
    from_old.train_round(4, np.random.default_rng(2), 1)
    _assert_equal(_params(from_old.net), _params(straight.net))


def test_snapshot_restore_undoes_a_round():
    model = _model()
    model.train_round(2, np.random.default_rng(9), 0)
    snap = model.snapshot()
    before = _params(model.net)
    model.add(*np.ones((2, 1, STEPS + 1, 2), dtype=np.float32), np.ones(1, dtype=np.float32))
    model.train_round(3, np.random.default_rng(3), 1)
    model.restore_snapshot(snap)
    _assert_equal(_params(model.net), before)
    assert model.buffer.size == 20
    again = _model()
    again.train_round(2, np.random.default_rng(9), 0)
    model.train_round(2, np.random.default_rng(5), 1)
    again.train_round(2, np.random.default_rng(5), 1)
    _assert_equal(_params(model.net), _params(again.net))
