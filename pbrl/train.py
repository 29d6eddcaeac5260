"""One experiment: the GA evolves memory policies, selecting on a TCN's predicted returns (or on
the true return), while a synthetic teacher's preferences train the TCN. Reads top to bottom.

Per generation g:
  1. 16 children = uniformly drawn parents + N(0, sigma^2) noise (appendix A.1);
  2. children and parents each play one episode (32 training episodes, one batched rollout);
  3. selection signal = the model's predicted return (or the true return); keep the best 16 of 32;
  4. the n_best kept policies play fresh eval episodes: their mean true return is mean-of-best-8;
  5. (model conditions) the schedule asks preferences between this generation's training
     episodes, which join the buffer; the model takes a few minibatch steps of Bradley-Terry loss;
  6. everything is logged, and the log is flushed.
"""

from __future__ import annotations

import copy
import json
import math
import time
from dataclasses import dataclass
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch

import pbrl
from pbrl import checkpoint, ga, jobdir, rng as rngs
from pbrl.config import RunConfig, to_dict, validate
from pbrl.log.writer import RunLog
from pbrl.models import bradley_terry as bt
from pbrl.models.tcn import TCN, TCNSpec, parameter_count
from pbrl.policy import PolicySpec, init_population
from pbrl.preferences import PreferenceBuffer, ask
from pbrl.rollout import rollout
from pbrl.signals import StopRequest
from pbrl.tasks import TASK_ENVS

# Choices the paper leaves open, written into every log's metadata (README "Choices").
CHOICES = {
    "policy_init": "PyTorch nn.Linear default: U(-1/sqrt(fan_in), 1/sqrt(fan_in)) for weights and biases",
    "history_order": "oldest to newest observation, zero-padded at episode start",
    "actions": "clipped to the action space before the env, the model and the log see them",
    "model_init": "model.init: normal_0.01 = conv and head weights N(0, 0.01); cited_code = PyTorch default for weight-normed convs, N(0, 0.01) for downsample and head; biases PyTorch default",
    "dropout": "model.dropout after each ReLU of a block, training steps only; masks from the run's dropout stream",
    "model_input": "per step the observation O_t and the action A_t chosen on it",
    "optimizer": "Adam",
    "ties": "teacher labels equal returns a tie (target 0.5); ties are left out of accuracy",
    "order": "rollout, predict, select, eval, query, train: selection uses the model from before this generation's queries",
    "query_pairs": "two distinct episodes drawn uniformly from this generation's 32 training episodes",
    "schedule": "ask one at a time until `patience` consecutive fresh predictions are correct, at most max_per_generation",
    "eval": "the n_best highest-signal policies of the kept population, fresh reset seeds, true return",
    "rewards": "float32 per step; true return = their sum accumulated in float64",
}


class NonFiniteError(RuntimeError):
    """A loss or prediction became NaN or infinite."""


class RunInterrupted(RuntimeError):
    """SIGTERM or Ctrl-C: the run wrote a checkpoint and closed its log; run again to resume."""

    def __init__(self, message: str, signal: str):
        super().__init__(message)
        self.signal = signal


@dataclass
class Summary:
    generations: int
    episodes: int
    eval_episodes: int
    preferences: int
    mean_best8: float
    log_path: Path
    wall_s: float
    resumed_from: int | None  # the generation a resumed run went on from


def run(cfg: RunConfig, out_dir: Path) -> Summary:
    validate(cfg)
    config = to_dict(cfg)
    job = jobdir.prepare(Path(out_dir), config)  # skip, resume or start; all before any compute
    start = time.perf_counter()
    torch.set_num_threads(cfg.threads)
    task = TASK_ENVS[cfg.task.name]
    spec = PolicySpec(task.obs_dim, task.act_dim, cfg.history, tuple(cfg.task.hidden))
    rng = rngs.streams(cfg.seed)
    n_pop, n_children, n_best = cfg.task.population, cfg.task.children, cfg.eval.n_best
    train_env = gym.make_vec(task.env_id, num_envs=n_children + n_pop, vectorization_mode="vector_entry_point")
    eval_env = gym.make_vec(task.env_id, num_envs=n_best, vectorization_mode="vector_entry_point")

    model = optimizer = buffer = None
    if cfg.model_spec is not None:
        m = cfg.model_spec
        tcn_spec = TCNSpec(task.obs_dim + task.act_dim, m.channels, m.levels, m.kernel_size)
        model = TCN(
            tcn_spec, generator=rngs.torch_generator(rng["model_init"]), init=cfg.model.init,
            dropout=cfg.model.dropout, dropout_generator=rngs.torch_generator(rng["dropout"]),
        )  # fmt: skip
        model.eval()  # dropout (if any) only inside training rounds
        optimizer = torch.optim.Adam(model.parameters(), lr=cfg.train.lr, foreach=True)  # same numbers, less overhead
        buffer = PreferenceBuffer(task.steps, tcn_spec.in_channels)

    if job.payload is not None:
        state = checkpoint.restore(job.payload, rng, model, optimizer, buffer)
    else:
        state = checkpoint.LoopState(
            generation=0,
            parents=init_population(spec, n_pop, rng["policy_init"]),
            parent_ids=np.arange(n_pop, dtype=np.int64),
            next_id=n_pop, episode=0, train_episodes=0, preferences=0, mean_best8=math.nan,
        )  # fmt: skip
    resumed_from = state.generation if job.payload is not None else None

    job.dir.mkdir(parents=True, exist_ok=True)
    log = RunLog(job.write_path, _metadata(cfg, spec, model), cfg.log.chunk_size, cfg.log.compression)
    if job.resume_from is not None:
        log.copy_prefix(job.resume_from, before_generation=state.generation)

    def save_checkpoint(at: checkpoint.LoopState) -> None:
        checkpoint.save(job.checkpoint_path, config, at, rng, model, optimizer, buffer)

    bar = _progress(cfg, state.generation)
    status, reason = "failed", ""
    try:
        with StopRequest() as stop:
            while state.generation < cfg.generations:
                boundary = _snapshot(state, rng, model, optimizer, buffer)
                try:
                    state = _generation(cfg, state, spec, task, rng, train_env, eval_env, model, optimizer, buffer, log)
                except NonFiniteError as err:
                    _restore_snapshot(boundary, rng, model, optimizer, buffer)
                    save_checkpoint(boundary[0])
                    reason = str(err)
                    raise
                log.flush()
                if bar is not None:
                    bar.update(1)
                    bar.set_postfix(episodes=state.train_episodes, prefs=state.preferences, best8=f"{state.mean_best8:.3f}", refresh=False)
                if stop.signal is not None and state.generation < cfg.generations:
                    save_checkpoint(state)
                    status, reason = "interrupted", stop.signal
                    raise RunInterrupted(f"{stop.signal} at generation {state.generation}: checkpoint written, run again to resume", stop.signal)
                if state.generation % cfg.checkpoint.every == 0 and state.generation < cfg.generations:
                    save_checkpoint(state)
        status = "complete"
    except BaseException as err:
        reason = reason or f"{type(err).__name__}: {err}"
        raise
    finally:
        if bar is not None:
            bar.close()
        log.close(status, generations=state.generation, reason=reason)
        job.commit()
        train_env.close()
        eval_env.close()
    job.checkpoint_path.unlink(missing_ok=True)  # the complete log is the record; the checkpoint is spent
    return Summary(
        cfg.generations, state.train_episodes, state.episode - state.train_episodes, state.preferences,
        state.mean_best8, job.log_path, time.perf_counter() - start, resumed_from,
    )  # fmt: skip


def _generation(cfg, state, spec, task, rng, train_env, eval_env, model, optimizer, buffer, log) -> checkpoint.LoopState:
    """Run generation state.generation, log it, and return the state after it."""
    g, n_pop, n_children, n_best = state.generation, cfg.task.population, cfg.task.children, cfg.eval.n_best
    episode, preferences = state.episode, state.preferences

    # 1. Reproduction and mutation.
    children, picked = ga.reproduce(state.parents, n_children, cfg.task.sigma, rng["mutation"])
    child_ids = np.arange(state.next_id, state.next_id + n_children, dtype=np.int64)
    candidates = np.concatenate([children, state.parents])
    ids = np.concatenate([child_ids, state.parent_ids])
    parent_of = np.concatenate([state.parent_ids[picked], np.full(n_pop, -1, dtype=np.int64)])

    # 2. One episode per child and per parent.
    eps = rollout(train_env, spec, candidates, rngs.reset_seeds(rng["train_seeds"], n_children + n_pop), task.steps)
    true_returns = eps.returns

    # 3. Selection on the condition's signal: the model's predicted return (one batched call) or the true return.
    if model is not None:
        features = eps.features()
        with torch.no_grad():
            predicted = model.predict_returns(torch.from_numpy(features)).double().numpy()
        if not np.isfinite(predicted).all():
            raise NonFiniteError(f"non-finite predicted return in generation {g}, round {g}")
        signal = predicted
    else:
        predicted = np.full(n_children + n_pop, math.nan)
        signal = true_returns
    keep = ga.select(signal, n_pop)
    parents, parent_ids, kept_signal = candidates[keep], ids[keep], signal[keep]

    # 4. Mean-of-best-8 on fresh episodes with the true return.
    evals = rollout(eval_env, spec, parents[:n_best], rngs.reset_seeds(rng["eval_seeds"], n_best), task.steps)
    mean_best8 = float(evals.returns.mean())

    first_train = episode
    for role, rows in (("child", slice(0, n_children)), ("parent", slice(n_children, None))):
        log.episodes(
            episode + rows.indices(n_children + n_pop)[0], g, role,
            eps.obs[rows], eps.actions[rows], eps.rewards[rows], true_returns[rows], eps.seeds[rows],
            ids[rows], parent_of[rows], predicted[rows], signal[rows],
        )  # fmt: skip
    episode += n_children + n_pop
    log.episodes(
        episode, g, "eval", evals.obs, evals.actions, evals.rewards, evals.returns, evals.seeds,
        parent_ids[:n_best], np.full(n_best, -1), np.full(n_best, math.nan), np.full(n_best, math.nan),
    )  # fmt: skip
    episode += n_best
    train_episodes = state.train_episodes + n_children + n_pop

    # 5. Preferences between this generation's training episodes, then a training round.
    if model is not None:
        q = ask(rng["query"], predicted, true_returns, cfg.schedule.patience, cfg.schedule.max_per_generation)
        for k in range(len(q.a)):
            log.preference(
                preference=preferences + k, generation=g,
                episode_a=first_train + int(q.a[k]), episode_b=first_train + int(q.b[k]),
                label=q.labels[k], prob_first=float(q.prob_first[k]),
                return_a=float(true_returns[q.a[k]]), return_b=float(true_returns[q.b[k]]),
            )  # fmt: skip
        buffer.add(features[q.a], features[q.b], q.targets)
        preferences += len(q.a)
        steps = cfg.train.steps_per_generation + cfg.train.steps_per_preference * len(q.a)
        losses, accuracies = _train_round(model, optimizer, buffer, cfg, steps, rng["minibatch"], g)
        log.model_round(
            round=g, generation=g, episodes=train_episodes, preferences=preferences, queries=len(q.a),
            fresh_accuracy=_nanmean(q.correct), loss=_nanmean(losses), train_accuracy=_nanmean(accuracies),
            steps=len(losses), decision=q.decision, streak=q.streak,
        )  # fmt: skip

    log.generation(
        generation=g, episodes=train_episodes, preferences=preferences, mean_best8=mean_best8,
        best_signal=float(kept_signal[0]), mean_signal=float(kept_signal.mean()), eval_episodes=n_best,
    )  # fmt: skip
    return checkpoint.LoopState(
        g + 1, parents, parent_ids, state.next_id + n_children, episode, train_episodes, preferences, mean_best8
    )


def _snapshot(state, rng, model, optimizer, buffer):
    """What a checkpoint of this generation boundary needs, should the generation fail.

    Taken every generation, so tensors are cloned rather than deep-copied (copy.deepcopy of a
    state dict costs ~10x more: Python-level work per tensor)."""
    return (
        state,
        {k: g.bit_generator.state for k, g in rng.items()},
        None if model is None else {k: v.clone() for k, v in model.state_dict().items()},
        None if optimizer is None else _clone_optimizer_state(optimizer.state_dict()),
        None if buffer is None else buffer.size,
        None if model is None else model.dropout_generator.get_state(),
    )


def _clone_optimizer_state(state: dict) -> dict:
    return {
        "state": {i: {k: v.clone() if torch.is_tensor(v) else v for k, v in s.items()} for i, s in state["state"].items()},
        "param_groups": copy.deepcopy(state["param_groups"]),
    }


def _restore_snapshot(snapshot, rng, model, optimizer, buffer) -> None:
    _, rng_states, model_state, optimizer_state, buffer_size, dropout_state = snapshot
    for k, g in rng.items():
        g.bit_generator.state = rng_states[k]
    if model is not None:
        model.load_state_dict(model_state)
        optimizer.load_state_dict(optimizer_state)
        buffer.size = buffer_size
        model.dropout_generator.set_state(dropout_state)


def _train_round(model, optimizer, buffer, cfg: RunConfig, steps: int, rng: np.random.Generator, generation: int):
    """`steps` Adam steps on uniform minibatches of the buffer."""
    losses, accuracies = [], []
    model.train()
    for _ in range(steps):
        pairs, targets = buffer.sample(rng, cfg.train.batch_size)
        b = pairs.shape[0]
        returns = model.predict_returns(pairs.flatten(0, 1)).view(b, 2)  # one batched forward for both sides
        loss = bt.loss(returns[:, 0], returns[:, 1], targets)
        if not torch.isfinite(loss):
            raise NonFiniteError(f"non-finite training loss in generation {generation}, round {generation}")
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
        with torch.no_grad():
            p = bt.prob_first(returns[:, 0], returns[:, 1]).double().numpy()
        losses.append(float(loss.detach()))
        accuracies.append(_nanmean(bt.correct(p, targets.numpy())))
    model.eval()
    return np.array(losses), np.array(accuracies)


def _nanmean(x) -> float:
    x = np.asarray(x, dtype=np.float64)
    return float(np.nanmean(x)) if np.isfinite(x).any() else math.nan


def _metadata(cfg: RunConfig, spec: PolicySpec, model: TCN | None) -> dict[str, str]:
    m = cfg.model_spec
    return {
        "pbrl_version": pbrl.__version__,
        "schema_version": pbrl.log.schema.SCHEMA_VERSION,
        "config": json.dumps(to_dict(cfg), sort_keys=True),
        "task": cfg.task.name,
        "condition": cfg.condition.name,
        "seed": str(cfg.seed),
        "selection": cfg.condition.selection,
        "history": str(cfg.history),
        "kernel_size": str(m.kernel_size) if m else "",
        "model_channels": str(m.channels) if m else "",
        "model_levels": str(m.levels) if m else "",
        "policy_params": str(spec.n_params),
        "model_params": str(parameter_count(model)) if model else "",
        "receptive_field": str(model.spec.receptive_field) if model else "",
        "receptive_field_table1": str(model.spec.receptive_field_table1) if model else "",
        "steps_per_episode": str(TASK_ENVS[cfg.task.name].steps),
        "choices": json.dumps(CHOICES, sort_keys=True),
    }


def _progress(cfg: RunConfig, initial: int):
    if not cfg.log.progress:
        return None
    from tqdm.auto import tqdm

    desc = f"{cfg.task.name}/{cfg.condition.name}/seed{cfg.seed}"
    return tqdm(total=cfg.generations, initial=initial, desc=desc, unit="gen", mininterval=0.5)
