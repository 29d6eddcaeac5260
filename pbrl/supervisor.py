"""The job around the method: one run in its job directory, from start or checkpoint to its end.

What it does, and the method (pbrl/loop.py, handed in as a `Method`) never sees:
  - resume: the checkpoint's state, streams and signal back, the interrupted log's prefix and
    artifacts copied (pbrl/job/directory.py decided which);
  - checkpoints every checkpoint.every generations, the log synced before (pbrl/job/checkpoint.py),
    and what was learned attached to the log first (pbrl/job/artifacts.py);
  - stop requests (SIGTERM, Ctrl-C; pbrl/job/signals.py) and non-finite numbers inside a
    generation: every stream and the signal go back to the generation's start, checkpointed there;
  - the log's end record (complete | interrupted | failed, with a reason), the progress bar, the
    live view (pbrl/viz/live.py).
"""

from __future__ import annotations

import logging
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from pbrl import rng as rngs
from pbrl.config import RunConfig, to_dict, validate, validate_size
from pbrl.evolution.policy import PolicySpec
from pbrl.feedback import teachers
from pbrl.feedback.teacher import AnswerInterrupted
from pbrl.job import artifacts, checkpoint
from pbrl.job import directory as jobdir
from pbrl.job.signals import Stopped
from pbrl.log.writer import RunLog
from pbrl.loop_state import LoopState, Parts
from pbrl.models import factory
from pbrl.models.return_model import NonFiniteError, SelectionSignal
from pbrl.tasks.registry import TaskEnv, make_vec, task_env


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


@dataclass(frozen=True)
class Method:
    """The method a job runs (pbrl/loop.py): its first state, one generation, its log's metadata."""

    first_state: Callable[[RunConfig, PolicySpec, dict[str, np.random.Generator]], LoopState]
    generation: Callable[[Parts, LoopState], LoopState]
    metadata: Callable[[RunConfig, PolicySpec, SelectionSignal, TaskEnv], dict[str, str]]


@dataclass(frozen=True)
class Boundary:
    """A generation boundary to go back to, should the generation fail."""

    state: LoopState
    rng: dict[str, dict]
    signal: dict


def run(cfg: RunConfig, out_dir: Path, method: Method, on_start: Callable[[jobdir.Job], None] | None = None) -> Summary:
    """The run in `out_dir`; `on_start(job)` once the directory's decision is made (not for a refused or skipped run)."""
    validate(cfg)
    task = task_env(cfg.task)  # a gymnasium task's env is inspected here: bad input fails before anything is made
    validate_size(cfg, task.steps, task.obs_dim, task.act_dim)
    _import_optimiser_deps(cfg)
    with jobdir.open(Path(out_dir), to_dict(cfg)) as job:  # stop handlers, the lock, then skip / resume / start
        if on_start is not None:
            on_start(job)
        return Supervisor(cfg, task, job, method).run()


def _import_optimiser_deps(cfg: RunConfig) -> None:
    """torch.optim imports torch._dynamo when the first optimiser is built (seconds on a busy machine): import
    it before the stop handlers are installed, so that no stop request waits for it (issue 28)."""
    if cfg.condition.model is not None:
        import torch._dynamo  # noqa: F401


class Supervisor:
    """One run in its locked, resolved job directory (`job.stop` has caught SIGTERM / Ctrl-C since
    before the copy). Its changing parts: the current state, and the log's end status and reason."""

    def __init__(self, cfg: RunConfig, task: TaskEnv, job: jobdir.Job, method: Method):
        self.cfg, self.task, self.job, self.method = cfg, task, job, method
        self.config = to_dict(cfg)  # what a checkpoint is compared against on resume
        self.status, self.reason = "failed", ""

    def run(self) -> Summary:
        cfg, task, job = self.cfg, self.task, self.job
        start = time.perf_counter()
        torch.set_num_threads(cfg.threads)
        self.spec = PolicySpec(task.obs_dim, task.act_dim, cfg.history, tuple(cfg.task.hidden))
        self.rng = rngs.streams(cfg.seed)
        self.signal = factory.make(cfg, task.obs_dim, task.act_dim, task.steps, self.rng)
        self.state = self._first_state()
        resumed_from = self.state.generation if job.payload is not None else None

        job.dir.mkdir(parents=True, exist_ok=True)
        train_env = make_vec(cfg.task, cfg.task.children + cfg.task.population)
        eval_env = make_vec(cfg.task, cfg.eval.n_best)
        live = _live_view(cfg, task, self.signal)  # before the log, so a viewer that fails to start leaves none
        metadata = self.method.metadata(cfg, self.spec, self.signal, task)
        self.log = RunLog(job.write_path, metadata, cfg.log.chunk_size, cfg.log.compression)
        if live is not None:
            self.log.listeners.append(live)  # it sees what is logged, and writes nothing
        if job.resume_from is not None:
            self.log.copy_prefix(job.resume_from, before_generation=self.state.generation)
            artifacts.copy_before(job.resume_from, self.log, before_generation=self.state.generation)

        bar = _progress(cfg, self.state.generation)
        try:
            with teachers.make(cfg, self.rng["teacher"]) as teacher:
                # a person's page: waits give up on a stop request; an interrupted run's answers are taken back
                teacher.attach(lambda: job.stop.signal is not None, job.previous_logs, self.state.generation)
                parts = Parts(
                    cfg, self.spec, task, self.rng, train_env, eval_env, self.signal, teacher, self.log, job.stop
                )
                self._generations(parts, bar)
                self._keep(self.state, final=True)
            self.status = "complete"
        except BaseException as err:
            self.reason = self.reason or f"{type(err).__name__}: {err}"
            raise
        finally:
            for view in (bar, live):
                if view is not None:
                    view.close()
            self.log.close(self.status, generations=self.state.generation, reason=self.reason)
            job.commit()
            train_env.close()
            eval_env.close()
        job.checkpoint_path.unlink(missing_ok=True)  # the complete log is the record; the checkpoint is spent
        s = self.state
        wall_s = time.perf_counter() - start
        return Summary(
            cfg.generations,
            s.train_episodes,
            s.episode - s.train_episodes,
            s.preferences,
            s.mean_best8,
            job.log_path,
            wall_s,
            resumed_from,
        )

    def _first_state(self) -> LoopState:
        """The checkpoint's state (its streams and signal put back too), or the method's first."""
        if self.job.payload is None:
            return self.method.first_state(self.cfg, self.spec, self.rng)
        state = LoopState(**checkpoint.restore(self.job.payload, self.rng, self.signal))
        logging.getLogger("pbrl").info("resuming from the checkpoint at generation %d", state.generation)
        return state

    def _generations(self, parts: Parts, bar) -> None:
        """The method's generations up to cfg.generations, checkpointed and stoppable between them."""
        cfg, stop = self.cfg, parts.stop
        while self.state.generation < cfg.generations:
            snapshot = {k: g.bit_generator.state for k, g in self.rng.items()}
            boundary = Boundary(self.state, snapshot, self.signal.snapshot())
            try:
                self.state = self.method.generation(parts, self.state)
            except (AnswerInterrupted, Stopped):  # SIGTERM / Ctrl-C inside the generation: back to its boundary
                self._back_to(boundary)
                at = f"{stop.signal} in generation {self.state.generation}"
                raise self._interrupted(
                    f"{at}: abandoned, checkpoint of its start written, run again to resume"
                ) from None
            except NonFiniteError as err:
                self._back_to(boundary)
                self.reason = str(err)
                raise
            parts.log.flush()
            _show(bar, self.state)
            more = self.state.generation < cfg.generations
            if stop.signal is not None and more:
                self._keep(self.state)
                self._checkpoint(self.state)
                raise self._interrupted(
                    f"{stop.signal} at generation {self.state.generation}: checkpoint written, run again to resume"
                )
            if self.state.generation % cfg.checkpoint.every == 0 and more:
                self._keep(self.state)
                self._checkpoint(self.state)

    def _interrupted(self, message: str) -> RunInterrupted:
        signal = self.job.stop.signal
        self.status, self.reason = "interrupted", signal
        return RunInterrupted(message, signal)

    def _checkpoint(self, at: LoopState) -> None:
        self.log.sync()  # the generations it continues after are on disk before it is (power loss, not only kills)
        checkpoint.save(self.job.checkpoint_path, self.config, at.checkpointed(), self.rng, self.signal)

    def _back_to(self, boundary: Boundary) -> None:
        """Undo a failed generation: every stream and the signal as at its start, checkpointed there."""
        for k, g in self.rng.items():
            g.bit_generator.state = boundary.rng[k]
        self.signal.restore_snapshot(boundary.signal)
        self._checkpoint(boundary.state)

    def _keep(self, at: LoopState, final: bool = False) -> None:
        """What was learned into the log (pbrl.job.artifacts), before the checkpoint that would skip it on resume."""
        if self.cfg.log.artifacts and at.parent_signals is not None:
            artifacts.save(
                self.log,
                at.generation - 1,
                final,
                at.parents,
                at.parent_ids,
                at.parent_signals,
                self.cfg,
                self.spec,
                self.task,
                self.signal,
            )


def _live_view(cfg: RunConfig, task: TaskEnv, signal: SelectionSignal):
    if cfg.log.live != "rerun":
        return None
    from pbrl.viz.live import LiveView  # rerun-sdk is imported only for log.live=rerun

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


def _show(bar, state: LoopState) -> None:
    if bar is None:
        return
    bar.update(1)
    bar.set_postfix(
        episodes=str(state.train_episodes),
        prefs=str(state.preferences),
        best8=f"{state.mean_best8:.3f}",
        refresh=False,
    )  # str: tqdm writes 1e+5
