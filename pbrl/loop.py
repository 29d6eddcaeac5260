"""The method (Fülle et al. 2023): a GA evolves memory policies, selecting on a TCN's predicted
returns (or on the true return), while a synthetic teacher's preferences train the TCN. Reads top
to bottom: `first_state`, then `generation` once per generation. The job around it (resume,
checkpoints, stop requests, artifacts, the log's end) is pbrl/supervisor.py's.

Per generation g:
  1. 16 children = uniformly drawn parents + N(0, sigma^2) noise (appendix A.1);
  2. children and parents each play one episode (32 training episodes, one batched rollout);
  3. selection signal = the model's predicted return (or the true return); keep the best 16 of 32;
  4. the n_best kept policies play fresh eval episodes: their mean true return is mean-of-best-8;
  5. every episode is logged;
  6. (model conditions) the schedule asks preferences between this generation's training
     episodes, which join the buffer; the model takes a few minibatch steps of Bradley-Terry loss
     (sections 3 and 4; pbrl/feedback/gather.py, for pairs, graded pairs and rankings alike);
  7. the generation's record; the supervisor flushes the log.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from pathlib import Path

import numpy as np

import pbrl
from pbrl import rng as rngs
from pbrl import supervisor
from pbrl.config import RunConfig, to_dict
from pbrl.evolution import ga
from pbrl.evolution.policy import PolicySpec, init_population
from pbrl.evolution.rollout import Episodes, rollout
from pbrl.feedback import gather, shapes
from pbrl.job import directory as jobdir
from pbrl.log.writer import EpisodeRecords
from pbrl.loop_state import LoopState, Parts
from pbrl.models.return_model import NonFiniteError, SelectionSignal
from pbrl.supervisor import RunInterrupted, Summary
from pbrl.tasks.registry import TaskEnv

__all__ = ["CHOICES", "NonFiniteError", "RunInterrupted", "Summary", "first_state", "generation", "metadata", "run"]

# Choices the paper leaves open, written into every log's metadata (docs/method.md, "Choices the paper leaves open").
CHOICES = {
    "policy_init": "PyTorch nn.Linear default: U(-1/sqrt(fan_in), 1/sqrt(fan_in)) for weights and biases",
    "history_order": "oldest to newest observation, zero-padded at episode start",
    "actions": "clipped to the action space before the env, the model and the log see them",
    "model_init": "model.init: normal_0.01 = conv and head weights N(0, 0.01); cited_code = PyTorch default for weight-normed convs, N(0, 0.01) for downsample and head; biases PyTorch default",
    "dropout": "model.dropout after each ReLU of a block, training steps only; masks from the run's dropout stream",
    "model_input": "model.input: paper = T + 1 steps, x_0 = (O_0, 0) and x_t = (O_t, A_{t-1}), each observation with the action that led to it, the final observation included (section 2.1's trajectory; footnote 15's -1 follows from it); obs_action = T steps, x_t = (O_t, A_t)",
    "optimizer": "Adam",
    "ties": "teacher labels equal returns a tie (target 0.5); ties are left out of accuracy",
    "order": "rollout, predict, select, eval, query, train: selection uses the model from before this generation's queries",
    "query_pairs": "two distinct episodes drawn uniformly from this generation's 32 training episodes",
    "schedule": "ask one at a time until `patience` consecutive fresh predictions are correct, at most max_per_generation",
    "hard_query_streak": "with query disagreement/entropy, early stopping alternates uniform probe pairs (first) with picks; only probes count toward the streak",
    "ensemble": "model.ensemble members as one grouped-convolution net, a bootstrap minibatch per member per step; selection on the members' mean predicted return",
    "eval": "the n_best highest-signal policies of the kept population, fresh reset seeds, true return",
    "rewards": "float32 per step; true return = their sum accumulated in float64",
}


def run(cfg: RunConfig, out_dir: Path, on_start: Callable[[jobdir.Job], None] | None = None) -> Summary:
    """The run in `out_dir` (a fresh start, a resume or a skip: pbrl/job/directory.py); `on_start(job)`
    once the directory's decision is made (not for a refused or skipped run)."""
    return supervisor.run(cfg, out_dir, supervisor.Method(first_state, generation, metadata), on_start)


def first_state(cfg: RunConfig, spec: PolicySpec, rng: dict[str, np.random.Generator]) -> LoopState:
    """Generation 0's parents: `task.population` policies of PyTorch's default init (appendix A.1)."""
    n_pop = cfg.task.population
    return LoopState(
        generation=0,
        parents=init_population(spec, n_pop, rng["policy_init"]),
        parent_ids=np.arange(n_pop, dtype=np.int64),
        next_id=n_pop,
        episode=0,
        train_episodes=0,
        preferences=0,
        mean_best8=math.nan,
    )


def generation(parts: Parts, state: LoopState) -> LoopState:
    """Run generation state.generation, log it, and return the state after it."""
    cfg, rng, log, task, spec = parts.cfg, parts.rng, parts.log, parts.task, parts.spec
    g, n_pop, n_children, n_best = state.generation, cfg.task.population, cfg.task.children, cfg.eval.n_best
    parts.stop.check()  # a stop requested between generations (or during a resume's copy)

    # ---- 1. Reproduction and mutation ----------------------------------------------------------
    children, picked = ga.reproduce(state.parents, n_children, cfg.task.sigma, rng["mutation"])
    child_ids = np.arange(state.next_id, state.next_id + n_children, dtype=np.int64)
    candidates = np.concatenate([children, state.parents])
    ids = np.concatenate([child_ids, state.parent_ids])
    parent_of = np.concatenate([state.parent_ids[picked], np.full(n_pop, -1, dtype=np.int64)])

    # ---- 2. One episode per child and per parent -----------------------------------------------
    seeds = rngs.reset_seeds(rng["train_seeds"], n_children + n_pop)
    eps = rollout(parts.train_env, spec, candidates, seeds, task.steps)
    parts.stop.check()

    # ---- 3. Selection on the condition's signal -------------------------------------------------
    # the members' mean predicted return (one batched call) or the true return
    pred = parts.signal.predict(eps, g)
    keep = ga.select(pred.signal, n_pop)
    parents, parent_ids, parent_signals = candidates[keep], ids[keep], pred.signal[keep]

    # ---- 4. Mean-of-best-8 on fresh episodes with the true return -------------------------------
    seeds = rngs.reset_seeds(rng["eval_seeds"], n_best)
    evals = rollout(parts.eval_env, spec, parents[:n_best], seeds, task.steps)
    mean_best8 = float(evals.returns.mean())
    eval_predicted = parts.signal.predict(evals, g).predicted  # held out: never shown to model or teacher
    parts.stop.check()

    # ---- 5. Every episode into the log: children, parents, eval ---------------------------------
    first_train = state.episode
    for role, rows in (("child", slice(0, n_children)), ("parent", slice(n_children, None))):
        first = first_train + rows.indices(n_children + n_pop)[0]
        predicted, signal = pred.predicted[rows], pred.signal[rows]
        log.episodes(_records(first, g, role, eps.take(rows), ids[rows], parent_of[rows], predicted, signal))
    first_eval = first_train + n_children + n_pop
    no_parent, no_signal = np.full(n_best, -1), np.full(n_best, math.nan)
    log.episodes(_records(first_eval, g, "eval", evals, parent_ids[:n_best], no_parent, eval_predicted, no_signal))
    train_episodes = state.train_episodes + n_children + n_pop

    # ---- 6. Preferences between this generation's training episodes, then a training round ------
    preferences = state.preferences
    if parts.signal.learns:
        preferences = gather.feedback(parts, g, eps, pred, first_train, preferences, train_episodes)

    # ---- 7. The generation's record --------------------------------------------------------------
    log.generation(
        generation=g,
        episodes=train_episodes,
        preferences=preferences,
        mean_best8=mean_best8,
        best_signal=float(parent_signals[0]),
        mean_signal=float(parent_signals.mean()),
        eval_episodes=n_best,
    )
    return LoopState(
        generation=g + 1,
        parents=parents,
        parent_ids=parent_ids,
        next_id=state.next_id + n_children,
        episode=first_eval + n_best,
        train_episodes=train_episodes,
        preferences=preferences,
        mean_best8=mean_best8,
        parent_signals=parent_signals,
    )


def _records(
    first_index: int,
    g: int,
    role: str,
    eps: Episodes,
    policy_ids: np.ndarray,
    parent_ids: np.ndarray,
    predicted: np.ndarray,
    signal: np.ndarray,
) -> EpisodeRecords:
    """N episodes for the log, with their ids (N,), predicted returns (N,) and selection signals (N,)."""
    return EpisodeRecords(
        first_index=first_index,
        generation=g,
        role=role,
        obs=eps.obs,
        actions=eps.actions,
        rewards=eps.rewards,
        returns=eps.returns,
        seeds=eps.seeds,
        policy_ids=policy_ids,
        parent_ids=parent_ids,
        predicted=predicted,
        signal=signal,
        lengths=eps.lengths,
        final_obs=eps.final_obs,
    )


def metadata(cfg: RunConfig, spec: PolicySpec, signal: SelectionSignal, task: TaskEnv) -> dict[str, str]:
    """The log's `pbrl` metadata record: the config, the method's choices, the sizes."""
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
        **signal.metadata(),  # model_params (one member), receptive_field, receptive_field_table1, ensemble
        "teacher": cfg.teacher.name,
        "query": cfg.query.name,
        "schedule": cfg.schedule.name,
        "steps_per_episode": str(task.steps),  # the longest episode (a gymnasium task's may end earlier)
        "choices": json.dumps({**CHOICES, **shapes.choices(cfg)}, sort_keys=True),  # rankings, grades
    }
