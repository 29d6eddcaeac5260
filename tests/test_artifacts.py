"""Saved artifacts: the log keeps the kept population, the best policy and the return model, in a
format any safetensors reader opens, and they reproduce what the run logged."""

from __future__ import annotations

import shutil

import gymnasium as gym
import numpy as np
import pytest
import torch
from helpers import compose_run, messages
from mcap.reader import make_reader

import pbrl
from pbrl.job import artifacts
from pbrl.loop import run

GENERATIONS = 5  # checkpoint.every=2: artifacts after generations 1 and 3, and at the end (4)


@pytest.fixture(scope="module")
def model_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("artifacts")
    cfg = compose_run(
        [
            "task=copy_memory",
            "condition=return_model",
            f"budget.episodes={32 * GENERATIONS}",
            "seed=3",
            "checkpoint.every=2",
        ]
    )
    run(cfg, out)
    _, log = messages(out / "log.mcap")
    return out / "log.mcap", log


def _by_generation(log, g, role):
    return [e for e in log["/episode"] if e["generation"] == g and e["role"] == role]


def _features(eps):
    """The paper's input (model.input=paper) built by hand from the logged episodes: row 0 is
    (O_0, 0), row t is (O_t, A_{t-1}) for t = 1..T, with O_T the logged final observation."""
    rows = []
    for e in eps:
        t, d = e["steps"], e["obs_dim"]
        obs = list(np.reshape(e["observations"], (t, d))) + [np.asarray(e["final_observation"])]
        act = [np.zeros(e["act_dim"])] + list(np.reshape(e["actions"], (t, -1)))
        rows.append([np.concatenate([o, a]) for o, a in zip(obs, act)])
    return np.array(rows, dtype=np.float32)


def test_artifacts_are_safetensors_with_the_documented_arrays(model_run):
    safetensors_numpy = pytest.importorskip("safetensors.numpy")
    path, _ = model_run
    assert artifacts.generations(path) == [1, 3, 4]
    data = dict(artifacts.iter_attachments(path))[artifacts.attachment_name(4)]
    peer = safetensors_numpy.load(data)  # the peer library reads our bytes
    ours = artifacts.load(path)
    assert ours.generation == 4 and ours.final
    assert peer["population"].shape == (16, 369) and peer["population"].dtype == np.float32
    np.testing.assert_array_equal(peer["population"], ours.population)
    np.testing.assert_array_equal(peer["best_policy"], ours.population[0])
    np.testing.assert_array_equal(peer["policy_ids"], ours.policy_ids)
    assert sum(v.size for k, v in peer.items() if k.startswith("model.")) == 441  # Table 1's return model
    assert (np.diff(ours.signals) <= 0).all()  # highest signal first


def test_saved_population_reproduces_the_logged_eval_returns(model_run):
    path, log = model_run
    for g in (1, 3, 4):
        art = artifacts.load(path, generation=g)
        evals = sorted(_by_generation(log, g, "eval"), key=lambda e: e["episode"])
        # The eval episodes of generation g were played by the 8 highest-signal kept policies, in order.
        assert [e["policy_id"] for e in evals] == art.policy_ids[:8].tolist()
        for row, e in enumerate(evals):
            policy = artifacts.policy_from(art, int(art.policy_ids[row]))
            # A straightforward loop: one env, one step and one forward at a time.
            env = gym.make("pbrl/CopyMemory-v0")
            obs, _ = env.reset(seed=e["reset_seed"])
            window = np.zeros((policy.spec.history, 1), dtype=np.float32)
            total = 0.0
            for _ in range(e["steps"]):
                window = np.roll(window, -1, axis=0)
                window[-1] = obs
                obs, r, terminated, truncated, _ = env.step(policy(window.reshape(-1)))
                total += float(r)
            assert total == pytest.approx(e["true_return"], abs=1e-6)
        played = artifacts.policy_from(art).play([e["reset_seed"] for e in evals[:1]])
        assert played.returns[0] == evals[0]["true_return"]  # the batched rollout: exactly


def test_saved_model_gives_the_logged_predictions(model_run):
    path, log = model_run
    model = pbrl.load_model(path, generation=3)  # trained through generation 3: it selected generation 4
    assert isinstance(model, pbrl.models.tcn.TCN) and not model.training
    for role in ("child", "parent", "eval"):
        eps = sorted(_by_generation(log, 4, role), key=lambda e: e["episode"])
        pred = artifacts.predict_returns(model, _features(eps))
        np.testing.assert_allclose(pred, [e["predicted_return"] for e in eps], rtol=0, atol=1e-6)
    train = sorted(_by_generation(log, 4, "child") + _by_generation(log, 4, "parent"), key=lambda e: e["episode"])
    with torch.no_grad():  # the same 32-episode batch as the loop: bit for bit
        exact = model.predict_returns(torch.from_numpy(_features(train))).double().numpy()
    assert exact.tolist() == [e["predicted_return"] for e in train]


def test_eval_episodes_get_the_models_prediction(model_run):
    _, log = model_run
    evals = [e for e in log["/episode"] if e["role"] == "eval"]
    assert evals and all(np.isfinite(float(e["predicted_return"])) for e in evals)
    assert all(np.isnan(float(e["selection_signal"])) for e in evals)


def test_a_killed_runs_log_keeps_the_last_checkpoints_artifacts(model_run, tmp_path):
    path, log = model_run
    with open(path, "rb") as f:
        index = {a.name: a for a in make_reader(f).get_summary().attachment_indexes}
    cut = index[artifacts.attachment_name(3)]
    killed = tmp_path / "log.mcap"
    killed.write_bytes(path.read_bytes()[: cut.offset + cut.length + 100])  # what a kill right after it leaves
    assert artifacts.generations(killed) == [1, 3]
    art = artifacts.load(killed)
    assert art.generation == 3 and not art.final
    np.testing.assert_array_equal(art.population, artifacts.load(path, generation=3).population)
    with pytest.raises(artifacts.ArtifactError, match="no artifacts of generation 4"):
        artifacts.load(killed, generation=4)


def test_true_return_runs_keep_policies_without_a_model(tmp_path):
    cfg = compose_run(["task=copy_memory", "condition=true_return", "budget.episodes=64", "seed=1"])
    run(cfg, tmp_path)
    policy = pbrl.load_policy(tmp_path / "log.mcap")
    assert policy.generation == 1 and policy.spec.n_params == 369
    with pytest.raises(artifacts.ArtifactError, match="no return model"):
        pbrl.load_model(tmp_path / "log.mcap")


def test_resumed_log_keeps_the_artifacts_before_the_checkpoint(model_run, tmp_path):
    path, _ = model_run
    copy = tmp_path / "log.mcap"
    shutil.copy(path, copy)
    from pbrl.log.writer import RunLog

    out = RunLog(tmp_path / "resumed.mcap", {"x": "y"})
    out.copy_prefix(copy, before_generation=4)
    artifacts.copy_before(copy, out, before_generation=4)
    out.close("complete")
    assert artifacts.generations(tmp_path / "resumed.mcap") == [1, 3]
