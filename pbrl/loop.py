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

import json
import logging
import math
import sys
import time
from collections.abc import Callable
from contextlib import nullcontext
from dataclasses import dataclass, field
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch

import pbrl
from pbrl import rng as rngs
from pbrl.config import RunConfig, to_dict, validate, validate_size
from pbrl.evolution import ga
from pbrl.evolution.policy import PolicySpec, init_population
from pbrl.evolution.rollout import rollout
from pbrl.feedback import query, schedule, shapes
from pbrl.feedback import rank_loop as shapes_loop
from pbrl.feedback import teacher as teachers
from pbrl.job import artifacts, checkpoint
from pbrl.job import directory as jobdir
from pbrl.job.signals import Stopped, StopRequest
from pbrl.log.writer import RunLog
from pbrl.models import bradley_terry as bt
from pbrl.models import return_model
from pbrl.models.return_model import NonFiniteError, ReturnModel, TrueReturn, nanmean
from pbrl.tasks.registry import TaskEnv, make_vec, task_env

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


@dataclass
class Parts:
    """What every generation uses, fixed for the run (its changing state is in LoopState)."""

    cfg: RunConfig
    spec: PolicySpec
    task: TaskEnv
    rng: dict[str, np.random.Generator]
    train_env: gym.vector.VectorEnv
    eval_env: gym.vector.VectorEnv
    signal: ReturnModel | TrueReturn  # what the GA selects on, and what learns from preferences
    teacher: object  # pbrl.feedback.teacher's interface: answer(Query) -> Answer, source
    log: RunLog
    kept_signal: np.ndarray | None = None  # the last generation's kept population's signals (for pbrl.job.artifacts)
    stop: StopRequest = field(default_factory=StopRequest)  # the run's SIGTERM / Ctrl-C request


@dataclass
class Boundary:
    """A generation boundary to go back to, should the generation fail."""

    state: checkpoint.LoopState
    rng: dict[str, dict]
    signal: dict


def run(cfg: RunConfig, out_dir: Path, on_start: Callable[[jobdir.Job], None] | None = None) -> Summary:
    """The run in `out_dir`; `on_start(job)` once the directory's decision is made (not for a refused or skipped run)."""
    validate(cfg)
    task = task_env(cfg.task)  # a gymnasium task's env is inspected here: bad input fails before anything is made
    validate_size(cfg, task.steps, task.obs_dim, task.act_dim)
    with jobdir.open(Path(out_dir), to_dict(cfg)) as job:  # stop handlers, the lock, then skip / resume / start
        if on_start is not None:
            on_start(job)
        return _run(cfg, task, job)


def _run(cfg: RunConfig, task, job: jobdir.Job) -> Summary:
    """The run in its locked, resolved job directory (`job.stop` has caught SIGTERM / Ctrl-C since before the copy)."""
    config = to_dict(cfg)
    start = time.perf_counter()
    torch.set_num_threads(cfg.threads)
    spec = PolicySpec(task.obs_dim, task.act_dim, cfg.history, tuple(cfg.task.hidden))
    rng = rngs.streams(cfg.seed)
    n_pop, n_children, n_best = cfg.task.population, cfg.task.children, cfg.eval.n_best
    signal = return_model.make(cfg, task.obs_dim, task.act_dim, task.steps, rng)

    if job.payload is not None:
        state = checkpoint.restore(job.payload, rng, signal)
    else:
        state = checkpoint.LoopState(
            generation=0,
            parents=init_population(spec, n_pop, rng["policy_init"]),
            parent_ids=np.arange(n_pop, dtype=np.int64),
            next_id=n_pop,
            episode=0,
            train_episodes=0,
            preferences=0,
            mean_best8=math.nan,
        )
    resumed_from = state.generation if job.payload is not None else None
    if resumed_from is not None:
        logging.getLogger("pbrl").info(
            "resuming from the checkpoint at generation %d", resumed_from
        )  # at the start, not when it ends

    job.dir.mkdir(parents=True, exist_ok=True)
    train_env, eval_env = make_vec(cfg.task, n_children + n_pop), make_vec(cfg.task, n_best)
    live = _live_view(cfg, task, signal)  # log.live=rerun: before the log, so a viewer that fails to start leaves none
    log = RunLog(job.write_path, _metadata(cfg, spec, signal, task), cfg.log.chunk_size, cfg.log.compression)
    if live is not None:
        log.listeners.append(live)  # it sees what is logged, and writes nothing
    if job.resume_from is not None:
        log.copy_prefix(job.resume_from, before_generation=state.generation)

    def save_checkpoint(at: checkpoint.LoopState) -> None:
        log.sync()  # the generations it continues after are on disk before it is (power loss, not only kills)
        checkpoint.save(job.checkpoint_path, config, at, rng, signal)

    def back_to(boundary: Boundary) -> None:
        """Undo a failed generation: every stream and the signal as at its start, checkpointed there."""
        for k, g in rng.items():
            g.bit_generator.state = boundary.rng[k]
        signal.restore_snapshot(boundary.signal)
        save_checkpoint(boundary.state)

    def keep(at: checkpoint.LoopState, final: bool = False) -> None:
        """What was learned into the log (pbrl.job.artifacts), before the checkpoint that would skip it on resume."""
        if cfg.log.artifacts and parts.kept_signal is not None:
            artifacts.save(
                log, at.generation - 1, final, at.parents, at.parent_ids, parts.kept_signal, cfg, spec, task, signal
            )

    bar = _progress(cfg, state.generation)
    status, reason = "failed", ""
    try:
        with nullcontext(job.stop) as stop, teachers.make(cfg, rng["teacher"]) as teacher:
            if (
                teacher.source == "human"
            ):  # waits give up on SIGTERM / Ctrl-C; an interrupted run's answers are taken back
                teacher.attach(lambda: stop.signal is not None, teacher.previous_logs(job), state.generation)
            parts = Parts(cfg, spec, task, rng, train_env, eval_env, signal, teacher, log, stop=stop)
            while state.generation < cfg.generations:
                boundary = Boundary(state, {k: g.bit_generator.state for k, g in rng.items()}, signal.snapshot())
                try:
                    state = _generation(parts, state)
                except (
                    teachers.AnswerInterrupted,
                    Stopped,
                ):  # SIGTERM / Ctrl-C inside the generation: back to its boundary
                    back_to(boundary)
                    status, reason = "interrupted", stop.signal
                    raise RunInterrupted(
                        f"{stop.signal} in generation {state.generation}: abandoned, checkpoint of its start written, run again to resume",
                        stop.signal,
                    ) from None
                except NonFiniteError as err:
                    back_to(boundary)
                    reason = str(err)
                    raise
                log.flush()
                if bar is not None:
                    bar.update(1)
                    bar.set_postfix(
                        episodes=str(state.train_episodes),
                        prefs=str(state.preferences),
                        best8=f"{state.mean_best8:.3f}",
                        refresh=False,
                    )  # str: tqdm writes 1e+5
                if stop.signal is not None and state.generation < cfg.generations:
                    keep(state)
                    save_checkpoint(state)
                    status, reason = "interrupted", stop.signal
                    raise RunInterrupted(
                        f"{stop.signal} at generation {state.generation}: checkpoint written, run again to resume",
                        stop.signal,
                    )
                if state.generation % cfg.checkpoint.every == 0 and state.generation < cfg.generations:
                    keep(state)
                    save_checkpoint(state)
            keep(state, final=True)
        status = "complete"
    except BaseException as err:
        reason = reason or f"{type(err).__name__}: {err}"
        raise
    finally:
        if bar is not None:
            bar.close()
        if live is not None:
            live.close()
        log.close(status, generations=state.generation, reason=reason)
        job.commit()
        train_env.close()
        eval_env.close()
    job.checkpoint_path.unlink(missing_ok=True)  # the complete log is the record; the checkpoint is spent
    return Summary(
        cfg.generations,
        state.train_episodes,
        state.episode - state.train_episodes,
        state.preferences,
        state.mean_best8,
        job.log_path,
        time.perf_counter() - start,
        resumed_from,
    )


def _generation(parts: Parts, state: checkpoint.LoopState) -> checkpoint.LoopState:
    """Run generation state.generation, log it, and return the state after it."""
    cfg, rng, log, task, spec = parts.cfg, parts.rng, parts.log, parts.task, parts.spec
    g, n_pop, n_children, n_best = state.generation, cfg.task.population, cfg.task.children, cfg.eval.n_best
    episode, preferences = state.episode, state.preferences
    parts.stop.check()  # a stop requested between generations (or during a resume's copy)

    # 1. Reproduction and mutation.
    children, picked = ga.reproduce(state.parents, n_children, cfg.task.sigma, rng["mutation"])
    child_ids = np.arange(state.next_id, state.next_id + n_children, dtype=np.int64)
    candidates = np.concatenate([children, state.parents])
    ids = np.concatenate([child_ids, state.parent_ids])
    parent_of = np.concatenate([state.parent_ids[picked], np.full(n_pop, -1, dtype=np.int64)])

    # 2. One episode per child and per parent.
    eps = rollout(
        parts.train_env, spec, candidates, rngs.reset_seeds(rng["train_seeds"], n_children + n_pop), task.steps
    )
    parts.stop.check()

    # 3. Selection on the condition's signal: the members' mean predicted return (one batched call) or the true return.
    pred = parts.signal.predict(eps, g)
    keep = ga.select(pred.signal, n_pop)
    parents, parent_ids, kept_signal = candidates[keep], ids[keep], pred.signal[keep]
    parts.kept_signal = kept_signal

    # 4. Mean-of-best-8 on fresh episodes with the true return.
    evals = rollout(parts.eval_env, spec, parents[:n_best], rngs.reset_seeds(rng["eval_seeds"], n_best), task.steps)
    mean_best8 = float(evals.returns.mean())
    eval_predicted = parts.signal.predict(
        evals, g
    ).predicted  # held out: never shown to the model or the teacher; NaN without one
    parts.stop.check()

    first_train = episode
    for role, rows in (("child", slice(0, n_children)), ("parent", slice(n_children, None))):
        log.episodes(
            episode + rows.indices(n_children + n_pop)[0],
            g,
            role,
            eps.obs[rows],
            eps.actions[rows],
            eps.rewards[rows],
            eps.returns[rows],
            eps.seeds[rows],
            ids[rows],
            parent_of[rows],
            pred.predicted[rows],
            pred.signal[rows],
            eps.lengths[rows],
            final_obs=eps.final_obs[rows],
        )
    episode += n_children + n_pop
    log.episodes(
        episode,
        g,
        "eval",
        evals.obs,
        evals.actions,
        evals.rewards,
        evals.returns,
        evals.seeds,
        parent_ids[:n_best],
        np.full(n_best, -1),
        eval_predicted,
        np.full(n_best, math.nan),
        evals.lengths,
        final_obs=evals.final_obs,
    )
    episode += n_best
    train_episodes = state.train_episodes + n_children + n_pop

    # 5. Preferences between this generation's training episodes, then a training round.
    if parts.signal.learns:
        preferences = _feedback(parts, g, eps, pred, first_train, preferences, train_episodes)

    log.generation(
        generation=g,
        episodes=train_episodes,
        preferences=preferences,
        mean_best8=mean_best8,
        best_signal=float(kept_signal[0]),
        mean_signal=float(kept_signal.mean()),
        eval_episodes=n_best,
    )
    return checkpoint.LoopState(
        g + 1, parents, parent_ids, state.next_id + n_children, episode, train_episodes, preferences, mean_best8
    )


def _feedback(parts: Parts, g: int, eps, pred, first_train: int, preferences: int, train_episodes: int) -> int:
    """Ask this generation's preferences (schedule, query, teacher), log each, train on the answered
    ones; returns the preferences asked so far in the run. Rankings of query.k > 2: pbrl/feedback/rank_loop.py."""
    cfg, rng, log, model = parts.cfg, parts.rng, parts.log, parts.signal
    if cfg.query.k > 2:
        return shapes_loop.feedback(parts, g, eps, pred, first_train, preferences, train_episodes)
    n, predicted, true_returns = eps.returns.shape[0], pred.predicted, eps.returns
    plan = schedule.Plan(cfg, preferences, train_episodes)
    selector = query.Selector(cfg.query.name, cfg.query.candidates, rng["query"], pred.members, n)
    first = preferences
    answered_a, answered_b, targets, hits, grades = [], [], [], [], []
    while plan.more():
        parts.stop.check()
        probe = plan.probe()
        i, j, score = (*query.uniform_pair(rng["query"], n), math.nan) if probe else selector.next()
        ti, tj = int(eps.lengths[i]), int(eps.lengths[j])  # each episode's real steps, without the padding
        ask = teachers.Query(
            cfg.task.name,
            g,
            preferences,
            first_train + i,
            first_train + j,
            eps.obs[i, :ti],
            eps.obs[j, :tj],
            eps.actions[i, :ti],
            eps.actions[j, :tj],
            eps.rewards[i, :ti],
            eps.rewards[j, :tj],
            float(true_returns[i]),
            float(true_returns[j]),
        )
        answer = parts.teacher.answer(ask)
        p = 1.0 / (1.0 + np.exp(predicted[j] - predicted[i]))  # equation (2) on predicted returns
        hit = (
            math.nan
            if answer.label == "skip"
            else float(bt.correct(np.array([p]), np.array([bt.LABELS[answer.label]]))[0])
        )
        plan.record(hit, probe)
        log.preference(
            preference=preferences,
            generation=g,
            episode_a=ask.episode_a,
            episode_b=ask.episode_b,
            label=answer.label,
            prob_first=float(p),
            return_a=ask.return_a,
            return_b=ask.return_b,
            oracle_label=teachers.oracle_labels(true_returns[i : i + 1], true_returns[j : j + 1])[0],
            source=parts.teacher.source,
            query_score=score,
            response_s=answer.response_s,
            labeler=answer.labeler,
            grade=answer.grade,
        )
        if parts.teacher.source == "human":
            log.flush()  # a person's answer is on disk the moment it arrives
        preferences += 1
        hits.append(hit)
        if answer.label != "skip":  # a skipped pair is logged, never trained on
            (
                answered_a.append(i),
                answered_b.append(j),
                targets.append(bt.LABELS[answer.label]),
                grades.append(answer.grade),
            )
    a, b = np.array(answered_a, dtype=np.int64), np.array(answered_b, dtype=np.int64)
    graded = (
        {"grades": np.array(grades, dtype=np.int64)} if cfg.teacher.grades else {}
    )  # pbrl/models/shaped.py's GradedModel
    model.add(
        pred.features[a],
        pred.features[b],
        np.array(targets, dtype=np.float32),
        pred.lengths[a],
        pred.lengths[b],
        **graded,
    )
    train_round(parts, g, train_episodes, preferences, first, len(targets), hits, plan)
    return preferences


def train_round(
    parts: Parts, g: int, train_episodes: int, preferences: int, first: int, answered: int, hits: list, plan
) -> None:
    """The generation's training round after its queries: steps_per_generation + steps_per_preference
    per preference answered (pbrl/feedback/rank_loop.py passes preference-equivalents), then its /model record."""
    cfg = parts.cfg
    steps = cfg.train.steps_per_generation + cfg.train.steps_per_preference * answered
    with parts.stop.interruptible():  # a stop request raises at once: back_to undoes every step
        losses, accuracies = parts.signal.train_round(steps, parts.rng["minibatch"], g)
    parts.log.model_round(
        round=g,
        generation=g,
        episodes=train_episodes,
        preferences=preferences,
        queries=preferences - first,
        fresh_accuracy=nanmean(hits),
        loss=nanmean(losses),
        train_accuracy=nanmean(accuracies),
        steps=len(losses),
        decision=plan.decision,
        streak=plan.streak,
    )


def _metadata(cfg: RunConfig, spec: PolicySpec, signal: ReturnModel | TrueReturn, task: TaskEnv) -> dict[str, str]:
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
        "choices": json.dumps({**CHOICES, **shapes.choices(cfg)}, sort_keys=True),  # rankings, grades: pbrl/shapes
    }


def _live_view(cfg: RunConfig, task, signal):
    if cfg.log.live != "rerun":
        return None
    from pbrl.viz.live import LiveView

    return LiveView(
        cfg.log.live_addr,
        cfg.task.name,
        cfg.condition.name,
        cfg.seed,
        cfg.generations,
        task.steps,
        cfg.eval.n_best,
        signal.learns,
    )


def _progress(cfg: RunConfig, initial: int):
    if not cfg.log.progress or not sys.stderr.isatty():  # into a file, a bar's redraws are only clutter
        return None
    from tqdm.auto import tqdm

    desc = f"{cfg.task.name}/{cfg.condition.name}/seed{cfg.seed}"
    return tqdm(total=cfg.generations, initial=initial, desc=desc, unit="gen", mininterval=0.5)
