"""Typed run configuration. Hydra composes it in `pipelines/`; this package only sees dataclasses.

`validate(cfg)` checks every value before any compute is spent and names the offending key.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Optional

from pbrl.tasks import BUILTIN

INITS = ("normal_0.01", "cited_code")  # pbrl.models.tcn.INITS, without importing torch here
TEACHERS = ("oracle", "stochastic", "myopic", "mistake", "skip", "equal", "graded", "human")  # conf/teacher/ presets
QUERIES = ("uniform", "disagreement", "entropy")
SCHEDULES = ("early_stopping", "fixed_rate", "anneal")
TASKS = tuple(BUILTIN)  # the built-in tasks of the registry; any other name needs task.env_id (task=gym)
VECTOR_MODES = ("sync", "async")
CONDITIONS = ("return_model", "reward_model", "true_return", "no_memory")
SELECTIONS = ("model", "true_return")
MODEL_VARIANTS = ("return_model", "reward_model")


class ConfigError(ValueError):
    """A config value is invalid; the message names the key, the value and what is allowed."""


@dataclass
class ModelSpecConfig:
    """Size of one TCN (Table 1): neurons per layer, number of levels L, kernel size K."""

    channels: int = 4
    levels: int = 2
    kernel_size: int = 7


@dataclass
class TaskConfig:
    """One task with its Table 1 hyperparameters (or, for a gymnasium env, our own).

    name: a built-in task (`pbrl.tasks.BUILTIN`), or, with env_id set, the task's name in logs,
    run folders and figures. env_id: any registered gymnasium id (`task=gym`; "" for the built-ins).
    observe: the indices of the env's observation vector the agent and the model see (null = all).
    max_steps: the episode's time limit (null: the env's registered one). vector: gymnasium's
    SyncVectorEnv (`sync`) or AsyncVectorEnv (`async`, one process per sub-env).
    """

    name: str = "copy_memory"
    env_id: str = ""
    observe: Optional[list[int]] = None
    max_steps: Optional[int] = None
    vector: str = "sync"
    history: int = 4  # policy history length H
    hidden: list[int] = field(default_factory=lambda: [16, 16])
    sigma: float = 0.03  # mutation standard deviation
    population: int = 16
    children: int = 16
    return_model: ModelSpecConfig = field(default_factory=ModelSpecConfig)
    reward_model: ModelSpecConfig = field(default_factory=lambda: ModelSpecConfig(10, 2, 1))
    return_scale: float = 1.0  # typical spread of returns within a generation (teacher.return_scale's default)
    skip_below: Optional[float] = None  # the skip teacher's threshold for this task (conf/teacher/skip.yaml)
    question: str = "Which episode is better?"  # what a person labelling by hand is asked (teacher=human, analysis.label)


@dataclass
class ConditionConfig:
    """One experimental condition of section 4.2.

    selection: what the GA selects on: `model` (predicted return) or `true_return`.
    model: which of the task's TCN sizes is trained (`return_model`, `reward_model`); null without one.
    history: overrides the task's history length (1 = the memoryless policy); null keeps it.
    """

    name: str = "return_model"
    selection: str = "model"
    model: Optional[str] = "return_model"
    history: Optional[int] = None


@dataclass
class ModelConfig:
    """How the task's TCN starts and trains (README, "Choices"; the sizes are in the task).

    init: `normal_0.01` (every convolution and head weight N(0, 0.01)) or `cited_code` (what Bai et
    al.'s code effectively does: PyTorch's default for the weight-normed convolutions, N(0, 0.01)
    for the 1x1 downsample and the head). dropout: after each ReLU of a block, training only.
    """

    init: str = "normal_0.01"
    dropout: float = 0.0
    ensemble: int = 1  # K members run as one batched model; selection uses their mean predicted return


@dataclass
class BudgetConfig:
    episodes: int = 100_000  # training episodes (children + parents); eval episodes not counted


@dataclass
class ModelTrainConfig:
    """Bradley-Terry training of the return model on minibatches from the preference buffer."""

    lr: float = 3e-3
    batch_size: int = 16  # preference pairs per minibatch, drawn uniformly with replacement
    steps_per_generation: int = 0  # gradient steps in the training round after each generation ...
    steps_per_preference: int = 1  # ... plus this many per preference asked in that generation
    label_noise: float = 0.0  # eps_n: P(a > b) = eps_n / 2 + (1 - eps_n) sigmoid(G_a - G_b)
    ranking_loss: str = "plackett_luce"  # query.k > 2: plackett_luce (the ranking's likelihood) | pairwise (its implied pairs)


@dataclass
class TeacherConfig:
    """The synthetic teacher's B-Pref knobs (pbrl/teacher.py), applied in this order:
    gamma (G = sum_t gamma^(T-t) r_t), skip_below, beta (inf: the higher G wins), eps_mistake,
    eps_equal (a tie if |G_a - G_b| < eps_equal * return_scale). return_scale null: task.return_scale.
    name `human` plugs in pbrl.human instead (issue 10)."""

    name: str = "oracle"
    gamma: float = 1.0
    skip_below: Optional[float] = None
    beta: float = float("inf")
    return_scale: Optional[float] = None
    eps_mistake: float = 0.0
    eps_equal: float = 0.0
    # Graded pairs (pbrl/grades.py): ascending thresholds, in units of return_scale, on the judged
    # return difference: below the first an answer is "equal", then each threshold passed is one
    # grade stronger (1 to 3 of them: better / much better / slightly better first). [] = no grades.
    grades: list[float] = field(default_factory=list)
    # teacher=human (pbrl/human): where the labelling page is served, how long a query may wait
    # unanswered before it counts as skip (null: forever), and who labels when the page gives no name.
    host: str = "127.0.0.1"
    port: int = 0  # 0: any free port
    timeout_s: Optional[float] = None
    labeler: str = ""


@dataclass
class QueryConfig:
    """Which pairs are asked (pbrl/query.py): uniform, disagreement or entropy over `candidates`
    distinct pairs of the generation's training episodes (null: all of them)."""

    name: str = "uniform"
    candidates: Optional[int] = None
    k: int = 2  # episodes per query: 2 = a pair (the paper); k > 2 = a ranking of k episodes (pbrl/rankings)
    top: Optional[int] = None  # k > 2: the teacher ranks only its best `top` episodes (null: all k)


@dataclass
class ScheduleConfig:
    """How many preferences are asked (pbrl/schedule.py; README, "Query schedule").

    early_stopping: each generation asks one at a time and stops once the model has predicted
    `patience` fresh ones in a row correctly, or after `max_per_generation`.
    fixed_rate: one preference per `episodes_per_preference` training episodes.
    anneal: rl-teacher's label annealer, `total` preferences over the budget, `pretrain` of them at once.
    """

    name: str = "early_stopping"
    patience: int = 2
    max_per_generation: int = 16
    episodes_per_preference: float = 14.0
    total: int = 1000
    pretrain: int = 32


@dataclass
class EvalConfig:
    n_best: int = 8  # policies re-run on fresh episodes after each generation


@dataclass
class LogConfig:
    chunk_size: int = 1 << 20  # bytes per MCAP chunk before it is closed (also closed every generation)
    compression: str = "zstd"
    progress: bool = True
    live: str = "off"  # `rerun`: stream metrics and eval episodes to a Rerun viewer while training (pbrl.live)
    live_addr: str = "spawn"  # spawn | rerun+http://HOST:PORT/proxy | PATH.rrd
    artifacts: bool = True  # keep population, best policy and model in the log at checkpoints and the end (pbrl.artifacts)


@dataclass
class CheckpointConfig:
    every: int = 200  # generations between checkpoints (and one at SIGTERM / Ctrl-C / a failure)


@dataclass
class RunConfig:
    seed: int = 0
    threads: int = 1  # torch intra-op threads; 1 so that parallel jobs do not oversubscribe cores
    task: TaskConfig = field(default_factory=TaskConfig)
    condition: ConditionConfig = field(default_factory=ConditionConfig)
    budget: BudgetConfig = field(default_factory=BudgetConfig)
    model: ModelConfig = field(default_factory=ModelConfig)
    train: ModelTrainConfig = field(default_factory=ModelTrainConfig)
    teacher: TeacherConfig = field(default_factory=TeacherConfig)
    query: QueryConfig = field(default_factory=QueryConfig)
    schedule: ScheduleConfig = field(default_factory=ScheduleConfig)
    eval: EvalConfig = field(default_factory=EvalConfig)
    log: LogConfig = field(default_factory=LogConfig)
    checkpoint: CheckpointConfig = field(default_factory=CheckpointConfig)

    @property
    def history(self) -> int:
        return self.condition.history if self.condition.history is not None else self.task.history

    @property
    def model_spec(self) -> Optional[ModelSpecConfig]:
        return None if self.condition.model is None else getattr(self.task, self.condition.model)

    @property
    def return_scale(self) -> float:
        """The teacher's s: teacher.return_scale, or the task's when null."""
        return self.teacher.return_scale if self.teacher.return_scale is not None else self.task.return_scale

    @property
    def episodes_per_generation(self) -> int:
        return self.task.children + self.task.population

    @property
    def generations(self) -> int:
        return self.budget.episodes // self.episodes_per_generation


def _check(ok: bool, key: str, value, allowed: str) -> None:
    if not ok:
        raise ConfigError(f"invalid config: {key}={value!r}; allowed: {allowed}")


# Float keys where +inf is a meaningful value (NaN never is, nor -inf anywhere).
INFINITE_OK = {"teacher.beta": "inf: the teacher always prefers the higher return"}


def _check_finite(node, prefix: str = "") -> None:
    """Every float anywhere in the config (lists included) is finite, except +inf where INFINITE_OK says."""
    items = ((f.name, getattr(node, f.name)) for f in dataclasses.fields(node)) if dataclasses.is_dataclass(node) else ()
    for name, value in items:
        key = f"{prefix}{name}"
        if dataclasses.is_dataclass(value):
            _check_finite(value, f"{key}.")
            continue
        for i, v in enumerate(value if isinstance(value, (list, tuple)) else [value]):
            if isinstance(v, float) and not math.isfinite(v) and not (v == math.inf and key in INFINITE_OK):
                where = f"{key}[{i}]" if isinstance(value, (list, tuple)) else key
                allowed = "a finite number" + (", or inf" if key in INFINITE_OK else "")
                raise ConfigError(f"invalid config: {where}={v!r}; allowed: {allowed}")


def validate(cfg: RunConfig) -> RunConfig:
    """Raise ConfigError naming the first bad key; return cfg unchanged when all is well."""
    _check_finite(cfg)
    t, c = cfg.task, cfg.condition
    _check(isinstance(cfg.seed, int) and cfg.seed >= 0, "seed", cfg.seed, "an integer >= 0")
    _check(cfg.threads >= 1, "threads", cfg.threads, "an integer >= 1")
    _check(t.env_id != "???", "task.env_id", t.env_id, "a registered gymnasium id (task=gym needs task.env_id=...)")
    if not t.env_id:
        _check(t.name in TASKS, "task.name", t.name, ", ".join(TASKS) + ", or any name with task.env_id set (task=gym)")
        for key in ("observe", "max_steps"):
            _check(getattr(t, key) is None, f"task.{key}", getattr(t, key), "null for a built-in task (set task.env_id: task=gym)")
    else:
        _check(t.name not in TASKS and bool(t.name), "task.name", t.name, f"a name other than {', '.join(TASKS)} for a gymnasium env")
        obs = t.observe
        ok = obs is None or (len(obs) >= 1 and all(isinstance(i, int) and i >= 0 for i in obs) and len(set(obs)) == len(obs))
        _check(ok, "task.observe", obs, "null (all) or a non-empty list of distinct indices >= 0")
        _check(t.max_steps is None or t.max_steps >= 1, "task.max_steps", t.max_steps, "null or an integer >= 1")
    _check(t.vector in VECTOR_MODES, "task.vector", t.vector, ", ".join(VECTOR_MODES))
    _check(t.history >= 1, "task.history", t.history, "an integer >= 1")
    _check(len(t.hidden) >= 1 and all(h >= 1 for h in t.hidden), "task.hidden", t.hidden, "a non-empty list of integers >= 1")
    _check(t.sigma > 0, "task.sigma", t.sigma, "a number > 0")
    _check(t.population >= 1, "task.population", t.population, "an integer >= 1")
    _check(t.children >= 1, "task.children", t.children, "an integer >= 1")
    for variant in MODEL_VARIANTS:
        m = getattr(t, variant)
        _check(m.channels >= 1, f"task.{variant}.channels", m.channels, "an integer >= 1")
        _check(m.levels >= 1, f"task.{variant}.levels", m.levels, "an integer >= 1")
        _check(m.kernel_size >= 1, f"task.{variant}.kernel_size", m.kernel_size, "an integer >= 1")
    _check(c.name in CONDITIONS, "condition.name", c.name, ", ".join(CONDITIONS))
    _check(c.selection in SELECTIONS, "condition.selection", c.selection, ", ".join(SELECTIONS))
    if c.selection == "model":
        _check(c.model in MODEL_VARIANTS, "condition.model", c.model, ", ".join(MODEL_VARIANTS))
    else:
        _check(c.model is None, "condition.model", c.model, "null when condition.selection is true_return")
    _check(c.history is None or c.history >= 1, "condition.history", c.history, "null or an integer >= 1")
    _check(cfg.model.init in INITS, "model.init", cfg.model.init, ", ".join(INITS))
    _check(0.0 <= cfg.model.dropout < 1.0, "model.dropout", cfg.model.dropout, "a number in [0, 1)")
    _check(cfg.budget.episodes > 0, "budget.episodes", cfg.budget.episodes, "an integer > 0")
    _check(
        cfg.budget.episodes >= cfg.episodes_per_generation,
        "budget.episodes",
        cfg.budget.episodes,
        f"at least one generation ({cfg.episodes_per_generation} episodes = task.children + task.population)",
    )
    _check(cfg.train.lr > 0, "train.lr", cfg.train.lr, "a number > 0")
    _check(cfg.train.batch_size >= 1, "train.batch_size", cfg.train.batch_size, "an integer >= 1")
    _check(cfg.train.steps_per_generation >= 0, "train.steps_per_generation", cfg.train.steps_per_generation, "an integer >= 0")
    _check(cfg.train.steps_per_preference >= 0, "train.steps_per_preference", cfg.train.steps_per_preference, "an integer >= 0")
    _check(cfg.schedule.patience >= 1, "schedule.patience", cfg.schedule.patience, "an integer >= 1")
    _check(
        cfg.schedule.max_per_generation >= cfg.schedule.patience,
        "schedule.max_per_generation",
        cfg.schedule.max_per_generation,
        f"an integer >= schedule.patience ({cfg.schedule.patience})",
    )
    _validate_shape(cfg)  # before _validate_feedback: query.candidates' bound needs a valid query.k
    _validate_feedback(cfg)
    _validate_human(cfg.teacher)
    _check(
        1 <= cfg.eval.n_best <= t.population, "eval.n_best", cfg.eval.n_best, f"an integer in [1, task.population={t.population}]"
    )
    _check(cfg.checkpoint.every >= 1, "checkpoint.every", cfg.checkpoint.every, "an integer >= 1")
    _check(cfg.log.chunk_size >= 1024, "log.chunk_size", cfg.log.chunk_size, "an integer >= 1024")
    _check(cfg.log.compression in ("zstd", "lz4", "none"), "log.compression", cfg.log.compression, "zstd, lz4, none")
    _check(cfg.log.live in ("off", "rerun"), "log.live", cfg.log.live, "off, rerun")
    _check(
        cfg.log.live_addr == "spawn" or cfg.log.live_addr.endswith(".rrd") or cfg.log.live_addr.startswith(("rerun://", "rerun+http://", "rerun+https://")),
        "log.live_addr", cfg.log.live_addr, "spawn, rerun+http://HOST:PORT/proxy, or a path ending in .rrd",
    )  # fmt: skip
    return cfg


def _validate_feedback(cfg: RunConfig) -> None:
    """The teacher, the noise-aware loss, the ensemble, the query method and the schedule (issue 9)."""
    tc, q, s, m = cfg.teacher, cfg.query, cfg.schedule, cfg.model
    _check(tc.name in TEACHERS, "teacher.name", tc.name, ", ".join(TEACHERS))
    _check(0.0 < tc.gamma <= 1.0, "teacher.gamma", tc.gamma, "a number in (0, 1]")
    _check(tc.beta > 0, "teacher.beta", tc.beta, "a number > 0, or inf")
    _check(0.0 <= tc.eps_mistake <= 1.0, "teacher.eps_mistake", tc.eps_mistake, "a number in [0, 1]")
    _check(tc.eps_equal >= 0.0, "teacher.eps_equal", tc.eps_equal, "a number >= 0")
    _check(tc.return_scale is None or tc.return_scale > 0, "teacher.return_scale", tc.return_scale, "null or a number > 0")
    _check(cfg.task.return_scale > 0, "task.return_scale", cfg.task.return_scale, "a number > 0")
    _check(tc.skip_below is None or math.isfinite(tc.skip_below), "teacher.skip_below", tc.skip_below, "null or a finite number")
    if cfg.condition.selection != "model":
        default = TeacherConfig()
        changed = [f"teacher.{k}" for k in dataclasses.asdict(default) if getattr(tc, k) != getattr(default, k)]
        _check(
            not changed, ", ".join(changed), [getattr(tc, k.split(".")[1]) for k in changed],
            f"the oracle teacher's defaults: condition={cfg.condition.name} asks no preferences",
        )  # fmt: skip
    _check(0.0 <= cfg.train.label_noise < 1.0, "train.label_noise", cfg.train.label_noise, "a number in [0, 1)")
    _check(m.ensemble >= 1, "model.ensemble", m.ensemble, "an integer >= 1")
    _check(q.name in QUERIES, "query.name", q.name, ", ".join(QUERIES))
    if q.name != "uniform":
        _check(m.ensemble >= 2, "query.name, model.ensemble", f"{q.name}, {m.ensemble}", f"model.ensemble >= 2 for query={q.name}")
    n = cfg.episodes_per_generation
    _check(
        q.candidates is None or 1 <= q.candidates <= math.comb(n, q.k), "query.candidates", q.candidates,
        f"null (all) or an integer in [1, {math.comb(n, q.k)}] (distinct {'pairs' if q.k == 2 else f'sets of {q.k}'} of {n} training episodes)",
    )  # fmt: skip
    _check(s.name in SCHEDULES, "schedule.name", s.name, ", ".join(SCHEDULES))
    _check(s.episodes_per_preference > 0, "schedule.episodes_per_preference", s.episodes_per_preference, "a number > 0")
    _check(s.total >= 1, "schedule.total", s.total, "an integer >= 1")
    _check(0 <= s.pretrain <= s.total, "schedule.pretrain", s.pretrain, f"an integer in [0, schedule.total={s.total}]")


RANKING_LOSSES = ("plackett_luce", "pairwise")
MAX_CANDIDATE_SETS = 5000  # query.candidates=null with k > 2 scores every k-set: at most this many
MAX_ENTROPY_K = 6  # entropy over rankings sums over k! orders


def _validate_shape(cfg: RunConfig) -> None:
    """Rankings of query.k episodes and graded pairs (issue 24, pbrl/shapes)."""
    q, tc, n = cfg.query, cfg.teacher, cfg.episodes_per_generation
    _check(isinstance(q.k, int) and 2 <= q.k <= n, "query.k", q.k, f"an integer in [2, {n}] (episodes per query, at most the generation's {n})")
    _check(q.top is None or (q.k > 2 and 1 <= q.top < q.k), "query.top", q.top, "null (a full ranking), or with query.k > 2 an integer in [1, query.k - 1]")
    _check(cfg.train.ranking_loss in RANKING_LOSSES, "train.ranking_loss", cfg.train.ranking_loss, ", ".join(RANKING_LOSSES))
    if q.k > 2:
        _check(cfg.train.label_noise == 0.0, "train.label_noise, query.k", f"{cfg.train.label_noise}, {q.k}", "label_noise 0 with rankings (the noise-aware loss is for pairs)")
        if q.name != "uniform":
            _check(q.candidates is not None or math.comb(n, q.k) <= MAX_CANDIDATE_SETS, "query.candidates", q.candidates,
                   f"an integer with query.k={q.k}: all {math.comb(n, q.k)} sets are more than {MAX_CANDIDATE_SETS} to score")  # fmt: skip
        if q.name == "entropy":
            _check(q.k <= MAX_ENTROPY_K, "query.k", q.k, f"at most {MAX_ENTROPY_K} with query=entropy (its sum runs over k! rankings)")
    g = tc.grades
    ok = all(isinstance(t, (int, float)) and t >= 0 for t in g) and all(a < b for a, b in zip(g, g[1:])) and len(g) <= 3
    _check(ok, "teacher.grades", g, "[] or 1 to 3 strictly increasing thresholds >= 0, in units of the return scale")
    if g:
        _check(q.k == 2, "teacher.grades, query.k", f"{g}, {q.k}", "grades for pairs only (query.k=2)")
        _check(tc.eps_equal == 0.0, "teacher.grades, teacher.eps_equal", f"{g}, {tc.eps_equal}", "eps_equal 0 with grades (the first threshold is the equal band)")
        _check(cfg.train.label_noise == 0.0, "teacher.grades, train.label_noise", f"{g}, {cfg.train.label_noise}", "label_noise 0 with grades (the noise-aware loss is Bradley-Terry's)")


def _validate_human(tc: TeacherConfig) -> None:
    """The labelling page's keys (teacher=human, pbrl/human); checked for every teacher."""
    _check(isinstance(tc.host, str) and bool(tc.host.strip()), "teacher.host", tc.host, "a host name or IP address to serve the labelling page on")
    _check(0 <= tc.port <= 65535, "teacher.port", tc.port, "an integer in [0, 65535] (0: any free port)")
    ok = tc.timeout_s is None or (math.isfinite(tc.timeout_s) and tc.timeout_s > 0)
    _check(ok, "teacher.timeout_s", tc.timeout_s, "null (wait forever) or a number of seconds > 0")
    _check(len(tc.labeler) <= 200, "teacher.labeler", tc.labeler, "a name of at most 200 characters")
    if tc.name == "human":  # the page's socket must be bindable now, not after the log is opened
        from pbrl.human.net import BindError, check

        try:
            check(tc.host, tc.port)
        except BindError as err:
            raise ConfigError(f"invalid config: {err}") from err


def to_dict(cfg: RunConfig) -> dict:
    return dataclasses.asdict(cfg)
