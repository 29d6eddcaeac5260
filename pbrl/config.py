"""Typed run configuration. Hydra composes it in `pipelines/`; this package only sees dataclasses.

`validate(cfg)` checks every value before any compute is spent and names the offending key.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

from pbrl.tasks.registry import BUILTIN

INITS = ("normal_0.01", "cited_code")  # pbrl.models.tcn.INITS, without importing torch here
MODEL_INPUTS = ("paper", "obs_action")  # pbrl.models.model_input.INPUTS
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
    """Size of one TCN (Table 1)."""

    channels: int = 4  # neurons (channels) per layer, C
    levels: int = 2  # temporal blocks L; block i has dilation 2^i
    kernel_size: int = 7  # K; 1 makes every output see one step only: the reward model


@dataclass
class TaskConfig:
    """One task with its Table 1 hyperparameters (or, for a gymnasium env, our own): a built-in task
    (`pbrl.tasks.registry.BUILTIN`), or with `env_id` set any registered gymnasium env (`task=gym`)."""

    # a built-in task (copy_memory, pendulum_xy), or, with env_id set, the task's name in logs,
    # run folders and figure panels
    name: str = "copy_memory"
    env_id: str = ""  # any registered gymnasium id (task=gym; popgym-... ids import POPGym first); "" for the built-ins
    # the indices of the env's observation vector the policy and the model see (null: all; a
    # Discrete observation is one-hot first); gymnasium envs only
    observe: list[int] | None = None
    max_steps: int | None = None  # the episode's time limit (null: the env's registered one); gymnasium envs only
    vector: str = "sync"  # gymnasium's SyncVectorEnv (sync) or AsyncVectorEnv (async, a process per sub-env)
    history: int = 4  # policy history length H: the policy sees the last H observations
    hidden: list[int] = field(default_factory=lambda: [16, 16])  # the policy MLP's hidden layer widths
    sigma: float = 0.03  # mutation standard deviation
    population: int = 16  # parents kept each generation (each plays one training episode)
    children: int = 16  # children made each generation: copies of uniformly drawn parents plus N(0, sigma^2) noise
    return_model: ModelSpecConfig = field(default_factory=ModelSpecConfig)  # the return model's size
    reward_model: ModelSpecConfig = field(default_factory=lambda: ModelSpecConfig(10, 2, 1))  # the reward model's size
    return_scale: float = 1.0  # typical spread of returns within a generation (teacher.return_scale's default)
    skip_below: float | None = None  # the skip teacher's threshold for this task (conf/teacher/skip.yaml)
    question: str = (
        "Which episode is better?"  # what a person labelling by hand is asked (teacher=human, analysis.label)
    )


@dataclass
class ConditionConfig:
    """One experimental condition of section 4.2 (set with `condition=`)."""

    name: str = "return_model"  # the condition's name in logs, run folders and figures
    selection: str = "model"  # what the GA selects on: model (the predicted return) or true_return
    model: str | None = "return_model"  # which of the task's TCN sizes is trained; null without a model
    history: int | None = None  # overrides the task's history length (1: the memoryless policy); null keeps it


@dataclass
class ModelConfig:
    """How the task's TCN starts and trains (README, "Choices"; the sizes are in the task)."""

    # which observation each action is paired with (pbrl.models.model_input): paper (T + 1 steps, x_0 = (O_0, 0),
    # x_t = (O_t, A_{t-1}): the trajectory of the paper's section 2.1, final observation included) or
    # obs_action (T steps, x_t = (O_t, A_t): pbrl's input before log schema version 3)
    input: str = "paper"
    # normal_0.01: every convolution and head weight N(0, 0.01); cited_code: what Bai et al.'s code
    # effectively does (PyTorch's default for the weight-normed convolutions, N(0, 0.01) for the
    # 1x1 downsample and the head)
    init: str = "normal_0.01"
    dropout: float = 0.0  # dropout probability after each ReLU of a block, training steps only
    ensemble: int = 1  # K members run as one batched model; selection uses their mean predicted return


@dataclass
class BudgetConfig:
    """How long a run is."""

    episodes: int = 100_000  # training episodes (children + parents); eval episodes not counted


@dataclass
class ModelTrainConfig:
    """Bradley-Terry training of the return model on minibatches from the preference buffer."""

    lr: float = 3e-3  # Adam's learning rate
    batch_size: int = 16  # preference pairs per minibatch, drawn uniformly with replacement
    steps_per_generation: int = 0  # gradient steps in every training round, whatever was asked
    steps_per_preference: int = (
        1  # gradient steps in a round per preference asked in it (added to steps_per_generation)
    )
    label_noise: float = 0.0  # eps_n: P(a > b) = eps_n / 2 + (1 - eps_n) sigmoid(G_a - G_b)
    ranking_loss: str = (
        "plackett_luce"  # query.k > 2: plackett_luce (the ranking's likelihood) | pairwise (its implied pairs)
    )


@dataclass
class TeacherConfig:
    """Who answers the queries: the synthetic teacher's B-Pref knobs (pbrl/feedback/teacher.py), applied in
    the order gamma, skip_below, beta, eps_mistake, eps_equal; or, with name `human`, a person on
    the local labelling page (pbrl/human)."""

    name: str = "oracle"  # the preset's name (conf/teacher/); human: a person on the labelling page
    gamma: float = 1.0  # discount of the judged return G = sum_t gamma^(T-t) r_t (the last step weighs 1)
    skip_below: float | None = None  # no answer (label skip) when both returns are below this; null: never
    beta: float = float("inf")  # rationality: P(a preferred) = sigmoid(beta (G_a - G_b) / s); inf: the higher G wins
    return_scale: float | None = None  # s, the unit of return differences; null: task.return_scale
    eps_mistake: float = 0.0  # probability that first and second are swapped (ties are not)
    eps_equal: float = 0.0  # a tie if |G_a - G_b| < eps_equal * s
    # Graded pairs (pbrl/grades.py): ascending thresholds, in units of return_scale, on the judged
    # return difference: below the first an answer is "equal", then each threshold passed is one
    # grade stronger (1 to 3 of them: better / much better / slightly better first). [] = no grades.
    grades: list[float] = field(default_factory=list)
    host: str = "127.0.0.1"  # teacher=human: where the labelling page is served
    port: int = 0  # teacher=human: the page's port; 0: any free port
    timeout_s: float | None = (
        None  # teacher=human: seconds a query may wait unanswered before it counts as skip; null: forever
    )
    labeler: str = ""  # teacher=human: the name recorded when the page gives none


@dataclass
class QueryConfig:
    """Which pairs are asked (pbrl/feedback/query.py)."""

    name: str = (
        "uniform"  # uniform (two distinct training episodes), disagreement or entropy (need model.ensemble >= 2)
    )
    candidates: int | None = (
        None  # distinct pairs of the generation's training episodes that a query method scores; null: all
    )
    k: int = 2  # episodes per query: 2 = a pair (the paper); k > 2 = a ranking of k episodes (pbrl/shapes)
    top: int | None = None  # k > 2: the teacher ranks only its best `top` episodes (null: all k)


@dataclass
class ScheduleConfig:
    """How many preferences are asked (pbrl/feedback/schedule.py)."""

    name: str = "early_stopping"  # early_stopping, fixed_rate or anneal
    patience: int = 2  # early_stopping: stop asking once this many fresh preferences in a row were predicted right
    max_per_generation: int = 16  # early_stopping: at most this many preferences per generation
    episodes_per_preference: float = 14.0  # fixed_rate: one preference per this many training episodes
    total: int = 1000  # anneal: preferences over the whole budget
    pretrain: int = 32  # anneal: preferences asked at once in the first generation


@dataclass
class EvalConfig:
    """How the mean-of-best-8 is measured."""

    n_best: int = 8  # policies re-run on fresh episodes after each generation


@dataclass
class LogConfig:
    """What the run writes besides its MCAP log's records, and how."""

    chunk_size: int = 1 << 20  # bytes per MCAP chunk before it is closed (also closed every generation)
    compression: str = "zstd"  # the MCAP chunks' compression
    progress: bool = True  # a progress bar on the terminal
    live: str = "off"  # `rerun`: stream metrics and eval episodes to a Rerun viewer while training (pbrl.viz.live)
    live_addr: str = "spawn"  # spawn | rerun+http://HOST:PORT/proxy | PATH.rrd
    artifacts: bool = (
        True  # keep population, best policy and model in the log at checkpoints and the end (pbrl.job.artifacts)
    )


@dataclass
class CheckpointConfig:
    """Checkpoints for resuming."""

    every: int = 200  # generations between checkpoints (and one at SIGTERM / Ctrl-C / a failure)


@dataclass
class RunConfig:
    """One run: the task, the condition and everything else."""

    seed: int = 0  # decides everything: the named random streams are derived from it (pbrl/rng.py)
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
    def model_spec(self) -> ModelSpecConfig | None:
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
    items = (
        ((f.name, getattr(node, f.name)) for f in dataclasses.fields(node)) if dataclasses.is_dataclass(node) else ()
    )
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


SEED_MAX = 2**63 - 1  # seeds are int64 wherever they are held (analysis tables, Parquet exports)


def _check_seed(seed) -> None:
    _check(
        isinstance(seed, int) and 0 <= seed <= SEED_MAX,
        "seed",
        seed,
        f"an integer in [0, 2**63 - 1 = {SEED_MAX}] (int64)",
    )


def validate(cfg: RunConfig) -> RunConfig:
    """Raise ConfigError naming the first bad key; return cfg unchanged when all is well."""
    _check_finite(cfg)
    _validate_names(cfg)
    _validate_bounds(cfg)
    t, c = cfg.task, cfg.condition
    _check_seed(cfg.seed)
    _check(cfg.threads >= 1, "threads", cfg.threads, "an integer >= 1")
    _check(t.env_id != "???", "task.env_id", t.env_id, "a registered gymnasium id (task=gym needs task.env_id=...)")
    if not t.env_id:
        _check(t.name in TASKS, "task.name", t.name, ", ".join(TASKS) + ", or any name with task.env_id set (task=gym)")
        for key in ("observe", "max_steps"):
            _check(
                getattr(t, key) is None,
                f"task.{key}",
                getattr(t, key),
                "null for a built-in task (set task.env_id: task=gym)",
            )
    else:
        _check(
            t.name not in TASKS and bool(t.name),
            "task.name",
            t.name,
            f"a name other than {', '.join(TASKS)} for a gymnasium env",
        )
        obs = t.observe
        ok = obs is None or (
            len(obs) >= 1 and all(isinstance(i, int) and i >= 0 for i in obs) and len(set(obs)) == len(obs)
        )
        _check(ok, "task.observe", obs, "null (all) or a non-empty list of distinct indices >= 0")
        _check(t.max_steps is None or t.max_steps >= 1, "task.max_steps", t.max_steps, "null or an integer >= 1")
    _check(t.vector in VECTOR_MODES, "task.vector", t.vector, ", ".join(VECTOR_MODES))
    _check(t.history >= 1, "task.history", t.history, "an integer >= 1")
    _check(
        len(t.hidden) >= 1 and all(h >= 1 for h in t.hidden),
        "task.hidden",
        t.hidden,
        "a non-empty list of integers >= 1",
    )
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
    _check(cfg.model.input in MODEL_INPUTS, "model.input", cfg.model.input, ", ".join(MODEL_INPUTS))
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
    _check(
        cfg.train.steps_per_generation >= 0,
        "train.steps_per_generation",
        cfg.train.steps_per_generation,
        "an integer >= 0",
    )
    _check(
        cfg.train.steps_per_preference >= 0,
        "train.steps_per_preference",
        cfg.train.steps_per_preference,
        "an integer >= 0",
    )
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
        1 <= cfg.eval.n_best <= t.population,
        "eval.n_best",
        cfg.eval.n_best,
        f"an integer in [1, task.population={t.population}]",
    )
    _check(cfg.checkpoint.every >= 1, "checkpoint.every", cfg.checkpoint.every, "an integer >= 1")
    _check(cfg.log.chunk_size >= 1024, "log.chunk_size", cfg.log.chunk_size, "an integer >= 1024")
    _check(cfg.log.compression in ("zstd", "lz4", "none"), "log.compression", cfg.log.compression, "zstd, lz4, none")
    _check(cfg.log.live in ("off", "rerun"), "log.live", cfg.log.live, "off, rerun")
    _check(
        cfg.log.live_addr == "spawn"
        or cfg.log.live_addr.endswith(".rrd")
        or cfg.log.live_addr.startswith(("rerun://", "rerun+http://", "rerun+https://")),
        "log.live_addr",
        cfg.log.live_addr,
        "spawn, rerun+http://HOST:PORT/proxy, or a path ending in .rrd",
    )
    return cfg


def _validate_feedback(cfg: RunConfig) -> None:
    """The teacher, the noise-aware loss, the ensemble, the query method and the schedule (issue 9)."""
    tc, q, s, m = cfg.teacher, cfg.query, cfg.schedule, cfg.model
    _check(tc.name in TEACHERS, "teacher.name", tc.name, ", ".join(TEACHERS))
    _check(0.0 < tc.gamma <= 1.0, "teacher.gamma", tc.gamma, "a number in (0, 1]")
    _check(tc.beta > 0, "teacher.beta", tc.beta, "a number > 0, or inf")
    _check(0.0 <= tc.eps_mistake <= 1.0, "teacher.eps_mistake", tc.eps_mistake, "a number in [0, 1]")
    _check(tc.eps_equal >= 0.0, "teacher.eps_equal", tc.eps_equal, "a number >= 0")
    _check(
        tc.return_scale is None or tc.return_scale > 0, "teacher.return_scale", tc.return_scale, "null or a number > 0"
    )
    _check(cfg.task.return_scale > 0, "task.return_scale", cfg.task.return_scale, "a number > 0")
    _check(
        tc.skip_below is None or math.isfinite(tc.skip_below),
        "teacher.skip_below",
        tc.skip_below,
        "null or a finite number",
    )
    if cfg.condition.selection != "model":
        default = TeacherConfig()
        changed = [f"teacher.{k}" for k in dataclasses.asdict(default) if getattr(tc, k) != getattr(default, k)]
        _check(
            not changed,
            ", ".join(changed),
            [getattr(tc, k.split(".")[1]) for k in changed],
            f"the oracle teacher's defaults: condition={cfg.condition.name} asks no preferences",
        )
    _check(0.0 <= cfg.train.label_noise < 1.0, "train.label_noise", cfg.train.label_noise, "a number in [0, 1)")
    _check(m.ensemble >= 1, "model.ensemble", m.ensemble, "an integer >= 1")
    _check(q.name in QUERIES, "query.name", q.name, ", ".join(QUERIES))
    if q.name != "uniform":
        _check(
            m.ensemble >= 2,
            "query.name, model.ensemble",
            f"{q.name}, {m.ensemble}",
            f"model.ensemble >= 2 for query={q.name}",
        )
    n = cfg.episodes_per_generation
    _check(
        q.candidates is None or 1 <= q.candidates <= math.comb(n, q.k),
        "query.candidates",
        q.candidates,
        f"null (all) or an integer in [1, {math.comb(n, q.k)}] (distinct {'pairs' if q.k == 2 else f'sets of {q.k}'} of {n} training episodes)",
    )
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
    _check(
        isinstance(q.k, int) and 2 <= q.k <= n,
        "query.k",
        q.k,
        f"an integer in [2, {n}] (episodes per query, at most the generation's {n})",
    )
    _check(
        q.top is None or (q.k > 2 and 1 <= q.top < q.k),
        "query.top",
        q.top,
        "null (a full ranking), or with query.k > 2 an integer in [1, query.k - 1]",
    )
    _check(
        cfg.train.ranking_loss in RANKING_LOSSES,
        "train.ranking_loss",
        cfg.train.ranking_loss,
        ", ".join(RANKING_LOSSES),
    )
    if q.k > 2:
        _check(
            cfg.train.label_noise == 0.0,
            "train.label_noise, query.k",
            f"{cfg.train.label_noise}, {q.k}",
            "label_noise 0 with rankings (the noise-aware loss is for pairs)",
        )
        if q.name != "uniform":
            _check(
                q.candidates is not None or math.comb(n, q.k) <= MAX_CANDIDATE_SETS,
                "query.candidates",
                q.candidates,
                f"an integer with query.k={q.k}: all {math.comb(n, q.k)} sets are more than {MAX_CANDIDATE_SETS} to score",
            )
        if q.name == "entropy":
            _check(
                q.k <= MAX_ENTROPY_K,
                "query.k",
                q.k,
                f"at most {MAX_ENTROPY_K} with query=entropy (its sum runs over k! rankings)",
            )
    g = tc.grades
    ok = all(isinstance(t, (int, float)) and t >= 0 for t in g) and all(a < b for a, b in zip(g, g[1:])) and len(g) <= 3
    _check(ok, "teacher.grades", g, "[] or 1 to 3 strictly increasing thresholds >= 0, in units of the return scale")
    if g:
        _check(q.k == 2, "teacher.grades, query.k", f"{g}, {q.k}", "grades for pairs only (query.k=2)")
        _check(
            tc.eps_equal == 0.0,
            "teacher.grades, teacher.eps_equal",
            f"{g}, {tc.eps_equal}",
            "eps_equal 0 with grades (the first threshold is the equal band)",
        )
        _check(
            cfg.train.label_noise == 0.0,
            "teacher.grades, train.label_noise",
            f"{g}, {cfg.train.label_noise}",
            "label_noise 0 with grades (the noise-aware loss is Bradley-Terry's)",
        )


def _validate_human(tc: TeacherConfig) -> None:
    """The labelling page's keys (teacher=human, pbrl/human); checked for every teacher."""
    _check(
        isinstance(tc.host, str) and bool(tc.host.strip()),
        "teacher.host",
        tc.host,
        "a host name or IP address to serve the labelling page on",
    )
    _check(0 <= tc.port <= 65535, "teacher.port", tc.port, "an integer in [0, 65535] (0: any free port)")
    ok = tc.timeout_s is None or (math.isfinite(tc.timeout_s) and tc.timeout_s > 0)
    _check(ok, "teacher.timeout_s", tc.timeout_s, "null (wait forever) or a number of seconds > 0")
    _check(len(tc.labeler) <= 200, "teacher.labeler", tc.labeler, "a name of at most 200 characters")
    if tc.name == "human":  # the page's socket must be bindable now, not after the log is opened
        from pbrl.feedback.human.net import BindError, check

        try:
            check(tc.host, tc.port)
        except BindError as err:
            raise ConfigError(f"invalid config: {err}") from err


# --- Names used in paths, and bounds on a generation's work and memory (issue 21) ---------------

# Config strings that become part of a path (run folders, sweep subdirs, file names).
PATH_KEYS = ("task.name", "condition.name", "teacher.name", "query.name", "schedule.name", "model.init")


def _get(cfg, key: str):
    for part in key.split("."):
        cfg = getattr(cfg, part)
    return cfg


def check_path_part(key: str, value, hint: str = "") -> str:
    """`value` unchanged if it is safe as one component of a path, else ConfigError naming `key`."""
    text = str(value)
    ok = text not in ("", ".") and not any(c in text for c in ("/", "\\", "\0")) and ".." not in text
    _check(
        ok,
        key,
        value,
        "a non-empty name without a path separator (/ or \\) or '..' (it becomes part of the run's folder)" + hint,
    )
    return text


def _validate_names(cfg: RunConfig) -> None:
    for key in PATH_KEYS:
        # task=gym without task.env_id leaves the name, ${task.env_id}, empty: say what is missing
        gym = key == "task.name" and not cfg.task.env_id
        check_path_part(
            key, _get(cfg, key), "; task=gym needs task.env_id=... (the name defaults to it)" if gym else ""
        )


# Every key that sets how much work or memory a generation takes: its allowed range. The ranges are
# orders of magnitude above the paper's settings and keep a generation to seconds and about a GiB,
# so that a stop request is honoured within a SLURM grace period. Derived limits below.
BOUNDS: dict[str, tuple[float, float]] = {
    "threads": (1, 256),
    "budget.episodes": (1, 10**9),
    "task.history": (1, 1024),
    "task.hidden": (1, 4096),  # each layer; at most MAX_LAYERS layers
    "task.population": (1, 4096),
    "task.children": (1, 4096),
    "task.max_steps": (1, 100_000),  # null: the env's own limit (checked with the episode length below)
    **{
        f"task.{v}.{k}": r
        for v in MODEL_VARIANTS
        for k, r in (("channels", (1, 1024)), ("levels", (1, 16)), ("kernel_size", (1, 256)))
    },
    "model.ensemble": (1, 64),
    "train.batch_size": (1, 65_536),
    "train.steps_per_generation": (0, 100_000),
    "train.steps_per_preference": (0, 1000),
    "schedule.patience": (1, 10_000),
    "schedule.max_per_generation": (1, 10_000),
    "schedule.episodes_per_preference": (0, 1e9),  # > 0, and at most MAX_QUERIES per generation (below)
    "schedule.total": (1, 10**7),  # and at most MAX_QUERIES in anneal's first generation
    "schedule.pretrain": (0, 10_000),
    "query.candidates": (1, 10**6),
    "query.k": (2, 8192),  # and at most the generation's training episodes (_validate_shape)
    "query.top": (1, 8191),  # and below query.k
    "eval.n_best": (1, 4096),
    "log.chunk_size": (1024, 1 << 30),  # a chunk is held in memory until it is written
}
MAX_LAYERS = 16  # task.hidden
MAX_QUERIES = 10_000  # preferences asked in one generation
MAX_TRAIN_STEPS = 100_000  # gradient steps in one generation's training round
MAX_STEPS = 1 << 24  # episode steps of one generation (training and eval episodes)
MAX_POLICY_MACS = 1 << 34  # policy multiply-adds of one generation
MAX_MODEL_FLOATS = 1 << 28  # activations of one model forward (prediction or training step): 1 GiB


def _in_range(key: str, value, lo, hi) -> None:
    kind = "a number" if isinstance(value, float) else "an integer"
    _check(lo <= value <= hi, key, value, f"{kind} in [{lo:g}, {hi:g}]")


def queries_per_generation(cfg: RunConfig) -> int:
    """The most preferences one generation can ask under the schedule."""
    s, n = cfg.schedule, cfg.episodes_per_generation
    if s.name == "fixed_rate":
        return math.floor(n / s.episodes_per_preference) + 1
    if s.name == "anneal":  # the first generation asks most: the annealer is concave in the episodes
        from pbrl.feedback.schedule import owed

        return owed(cfg, n)
    return s.max_per_generation


def _validate_bounds(cfg: RunConfig) -> None:
    for key, (lo, hi) in BOUNDS.items():
        value = _get(cfg, key)
        for v in value if isinstance(value, list) else [value]:
            if v is not None and not (isinstance(v, float) and math.isnan(v)):  # NaN: _check_finite's message
                _in_range(key, v, lo, hi)
    _check(len(cfg.task.hidden) <= MAX_LAYERS, "task.hidden", cfg.task.hidden, f"at most {MAX_LAYERS} layers")
    s, n = cfg.schedule, cfg.episodes_per_generation
    if s.name == "fixed_rate":
        lo = n / MAX_QUERIES
        _check(
            s.episodes_per_preference >= lo,
            "schedule.episodes_per_preference",
            s.episodes_per_preference,
            f"a number in [{lo:g}, {BOUNDS['schedule.episodes_per_preference'][1]:g}]: at most {MAX_QUERIES} preferences per generation of {n} training episodes",
        )
    queries = queries_per_generation(cfg) if s.name != "anneal" or 0 <= s.pretrain <= s.total else 0
    _check(
        queries <= MAX_QUERIES,
        "schedule.total, schedule.pretrain",
        f"{s.total}, {s.pretrain}",
        f"at most {MAX_QUERIES} preferences in a generation; anneal's first generation would ask {queries} (budget.episodes={cfg.budget.episodes})",
    )
    steps = cfg.train.steps_per_generation + cfg.train.steps_per_preference * queries
    _check(
        steps <= MAX_TRAIN_STEPS,
        "train.steps_per_generation, train.steps_per_preference",
        f"{cfg.train.steps_per_generation}, {cfg.train.steps_per_preference}",
        f"at most {MAX_TRAIN_STEPS} training steps in a generation (steps_per_generation + steps_per_preference x up to {queries} preferences)",
    )
    if cfg.query.name != "uniform" and cfg.query.candidates is None:
        pairs = n * (n - 1) // 2
        _check(
            pairs <= BOUNDS["query.candidates"][1],
            "query.candidates",
            None,
            f"an integer in [1, {BOUNDS['query.candidates'][1]:g}]: null scores all {pairs} pairs",
        )
    builtin = BUILTIN.get(cfg.task.name) if not cfg.task.env_id else None
    if builtin is not None and cfg.condition.model in (
        None,
        *MODEL_VARIANTS,
    ):  # a gymnasium env's sizes: once inspected (pbrl.loop.run)
        validate_size(cfg, builtin.steps, builtin.obs_dim, builtin.act_dim)


def validate_size(cfg: RunConfig, steps: int, obs_dim: int, act_dim: int) -> None:
    """The limits that need the task's episode length and dimensions (a gymnasium env's are known
    once it is inspected): episode steps, policy multiply-adds and model activations per generation.
    ConfigError naming the keys, before any compute."""
    t, n = cfg.task, cfg.episodes_per_generation + cfg.eval.n_best
    keys = "task.population, task.children, eval.n_best" + (", task.max_steps" if t.env_id else "")
    _check(
        n * steps <= MAX_STEPS,
        keys,
        f"{n} episodes of {steps} steps",
        f"at most {MAX_STEPS} episode steps per generation",
    )
    widths = [cfg.history * obs_dim, *t.hidden, act_dim]
    params = sum(a * b + b for a, b in zip(widths, widths[1:]))
    macs = params * n * steps
    _check(
        macs <= MAX_POLICY_MACS,
        "task.history, task.hidden, " + keys,
        f"{params} policy parameters x {n * steps} steps",
        f"at most {MAX_POLICY_MACS} policy multiply-adds per generation",
    )
    m = cfg.model_spec
    if m is None:
        return
    pad = (m.kernel_size - 1) * 2 ** (m.levels - 1)  # the causal padding of the widest dilation
    sequences = max(cfg.episodes_per_generation, 2 * cfg.train.batch_size)
    floats = cfg.model.ensemble * m.channels * sequences * (steps + pad) * 2 * m.levels
    _check(
        floats <= MAX_MODEL_FLOATS,
        f"train.batch_size, model.ensemble, task.{cfg.condition.model}",
        f"{cfg.train.batch_size}, {cfg.model.ensemble}, {m.channels} channels x {m.levels} levels x kernel {m.kernel_size}",
        f"at most {MAX_MODEL_FLOATS} floats of activations in one model forward (here {floats}: ensemble x channels x "
        f"max(episodes per generation, 2 x batch_size) x (steps + padding {pad}) x 2 x levels)",
    )


def to_dict(cfg: RunConfig) -> dict:
    return dataclasses.asdict(cfg)
