"""The rules that tie keys together, and the derived limits on a generation's work and memory: code,
each registered with the keys it constrains and what it says in words (the configuration reference's
"Rules across keys"). A key's own allowed values are declared with the key (pbrl.config.schema).

The limits are orders of magnitude above the paper's settings and keep a generation to seconds and
about a GiB, so that a stop request is honoured within a SLURM grace period.
"""

from __future__ import annotations

import dataclasses
import importlib.util
import math
from collections.abc import Callable
from dataclasses import dataclass

from pbrl.config.builtin_tasks import BUILTIN, TaskEnv
from pbrl.config.keys import ConfigError, check, spec
from pbrl.config.schema import QueryConfig, RunConfig, ScheduleConfig, TeacherConfig
from pbrl.net import BindError
from pbrl.net import check as bind_check

TASKS = tuple(BUILTIN)  # the built-in tasks; any other name needs task.env_id (task=gym)
MAX_QUERIES = 10_000  # preferences asked in one generation
MAX_TRAIN_STEPS = 100_000  # gradient steps in one generation's training round
MAX_STEPS = 1 << 24  # episode steps of one generation (training and eval episodes)
MAX_POLICY_MACS = 1 << 34  # policy multiply-adds of one generation
MAX_MODEL_FLOATS = 1 << 28  # activations of one model forward (prediction or training step): 1 GiB
MAX_CANDIDATE_SETS = 5000  # query.candidates=null with k > 2 scores every k-set: at most this many
MAX_ENTROPY_K = 6  # entropy over rankings sums over k! orders
MAX_CANDIDATES = spec(QueryConfig, "candidates").max  # query.candidates' own bound


@dataclass(frozen=True)
class Rule:
    keys: tuple[str, ...]  # the keys it constrains (a section's name: all its keys)
    doc: str  # what it allows, in words
    check: Callable  # (cfg) -> None, or (cfg, task: TaskEnv) -> None for a sized rule; ConfigError if broken
    sized: bool = False  # needs the task's episode length and dimensions (pbrl.config.validate_size)


RULES: list[Rule] = []


def rule(keys: str, doc: str, sized: bool = False):
    """Register the decorated check as a Rule on `keys` (comma-separated)."""

    def register(fn: Callable) -> Callable:
        RULES.append(Rule(tuple(k.strip() for k in keys.split(",")), doc, fn, sized))
        return fn

    return register


@rule(
    "task.name, task.env_id",
    f"without task.env_id a built-in task ({', '.join(TASKS)}); with it (task=gym) any other name",
)
def _task_name(cfg: RunConfig) -> None:
    t = cfg.task
    if not t.env_id:
        check(t.name in TASKS, "task.name", t.name, ", ".join(TASKS) + ", or any name with task.env_id set (task=gym)")
    else:
        allowed = f"a name other than {', '.join(TASKS)} for a gymnasium env"
        check(t.name not in TASKS and bool(t.name), "task.name", t.name, allowed)


@rule("task.observe, task.max_steps", "null for a built-in task (without task.env_id)")
def _gym_only(cfg: RunConfig) -> None:
    for name in ("observe", "max_steps"):
        value = getattr(cfg.task, name)
        check(
            cfg.task.env_id or value is None,
            f"task.{name}",
            value,
            "null for a built-in task (set task.env_id: task=gym)",
        )


@rule("condition.model, condition.selection", "condition.model is null exactly when condition.selection is true_return")
def _condition_model(cfg: RunConfig) -> None:
    c = cfg.condition
    if c.selection == "model":
        check(c.model is not None, "condition.model", c.model, "return_model, reward_model")
    else:
        check(c.model is None, "condition.model", c.model, "null when condition.selection is true_return")


@rule("budget.episodes", "at least one generation: task.children + task.population episodes")
def _one_generation(cfg: RunConfig) -> None:
    n = cfg.episodes_per_generation
    allowed = f"at least one generation ({n} episodes = task.children + task.population)"
    check(cfg.budget.episodes >= n, "budget.episodes", cfg.budget.episodes, allowed)


@rule("schedule.max_per_generation, schedule.patience", "schedule.max_per_generation >= schedule.patience")
def _patience(cfg: RunConfig) -> None:
    s = cfg.schedule
    check(
        s.max_per_generation >= s.patience,
        "schedule.max_per_generation",
        s.max_per_generation,
        f"an integer >= schedule.patience ({s.patience})",
    )


@rule("eval.n_best", "at most task.population")
def _n_best(cfg: RunConfig) -> None:
    p = cfg.task.population
    check(cfg.eval.n_best <= p, "eval.n_best", cfg.eval.n_best, f"an integer in [1, task.population={p}]")


@rule("schedule.pretrain, schedule.total", "schedule.pretrain <= schedule.total")
def _pretrain(cfg: RunConfig) -> None:
    s = cfg.schedule
    check(s.pretrain <= s.total, "schedule.pretrain", s.pretrain, f"an integer in [0, schedule.total={s.total}]")


# --- Rankings of query.k episodes and graded pairs (issue 24) ----------------------------------


@rule("query.k", "at most the generation's training episodes (task.children + task.population)")
def _k(cfg: RunConfig) -> None:
    n = cfg.episodes_per_generation
    check(
        cfg.query.k <= n,
        "query.k",
        cfg.query.k,
        f"an integer in [2, {n}] (episodes per query, at most the generation's {n})",
    )


@rule("query.top, query.k", "query.top only with query.k > 2, and below query.k")
def _top(cfg: RunConfig) -> None:
    q = cfg.query
    allowed = "null (a full ranking), or with query.k > 2 an integer in [1, query.k - 1]"
    check(q.top is None or (q.k > 2 and q.top < q.k), "query.top", q.top, allowed)


@rule(
    "train.label_noise, query.k", "train.label_noise 0 with rankings (query.k > 2): the noise-aware loss is for pairs"
)
def _ranking_noise(cfg: RunConfig) -> None:
    noise, k = cfg.train.label_noise, cfg.query.k
    allowed = "label_noise 0 with rankings (the noise-aware loss is for pairs)"
    check(k == 2 or noise == 0.0, "train.label_noise, query.k", f"{noise}, {k}", allowed)


@rule(
    "query.candidates, query.k",
    f"with query.k > 2 and a query method other than uniform: an integer when all k-sets are more than {MAX_CANDIDATE_SETS}",
)
def _candidate_sets(cfg: RunConfig) -> None:
    q, n = cfg.query, cfg.episodes_per_generation
    if q.k > 2 and q.name != "uniform" and q.candidates is None:
        sets = math.comb(n, q.k)
        allowed = f"an integer with query.k={q.k}: all {sets} sets are more than {MAX_CANDIDATE_SETS} to score"
        check(sets <= MAX_CANDIDATE_SETS, "query.candidates", q.candidates, allowed)


@rule("query.k, query.name", f"at most {MAX_ENTROPY_K} with query=entropy (its sum runs over k! rankings)")
def _entropy_k(cfg: RunConfig) -> None:
    q = cfg.query
    allowed = f"at most {MAX_ENTROPY_K} with query=entropy (its sum runs over k! rankings)"
    check(q.name != "entropy" or q.k <= MAX_ENTROPY_K, "query.k", q.k, allowed)


@rule(
    "teacher.grades, query.k, teacher.eps_equal, train.label_noise",
    "grades for pairs only (query.k=2), with teacher.eps_equal 0 and train.label_noise 0",
)
def _grades(cfg: RunConfig) -> None:
    g, tc = cfg.teacher.grades, cfg.teacher
    if not g:
        return
    check(cfg.query.k == 2, "teacher.grades, query.k", f"{g}, {cfg.query.k}", "grades for pairs only (query.k=2)")
    check(
        tc.eps_equal == 0.0,
        "teacher.grades, teacher.eps_equal",
        f"{g}, {tc.eps_equal}",
        "eps_equal 0 with grades (the first threshold is the equal band)",
    )
    noise = cfg.train.label_noise
    check(
        noise == 0.0,
        "teacher.grades, train.label_noise",
        f"{g}, {noise}",
        "label_noise 0 with grades (the noise-aware loss is Bradley-Terry's)",
    )


# --- The teacher, the query method and the schedule (issue 9) ----------------------------------


@rule("teacher", "the oracle's defaults when condition.selection is true_return (no preferences are asked)")
def _no_teacher(cfg: RunConfig) -> None:
    if cfg.condition.selection == "model":
        return
    tc, default = cfg.teacher, TeacherConfig()
    changed = [f"teacher.{k}" for k in dataclasses.asdict(default) if getattr(tc, k) != getattr(default, k)]
    values = [getattr(tc, k.split(".")[1]) for k in changed]
    allowed = f"the oracle teacher's defaults: condition={cfg.condition.name} asks no preferences"
    check(not changed, ", ".join(changed), values, allowed)


@rule("query.name, model.ensemble", "model.ensemble >= 2 for query=disagreement or entropy")
def _ensemble(cfg: RunConfig) -> None:
    q, m = cfg.query, cfg.model
    check(
        q.name == "uniform" or m.ensemble >= 2,
        "query.name, model.ensemble",
        f"{q.name}, {m.ensemble}",
        f"model.ensemble >= 2 for query={q.name}",
    )


@rule("query.candidates, query.k", "at most the distinct sets of query.k of the generation's training episodes")
def _candidates(cfg: RunConfig) -> None:
    q, n = cfg.query, cfg.episodes_per_generation
    sets, what = math.comb(n, q.k), "pairs" if q.k == 2 else f"sets of {q.k}"
    allowed = f"null (all) or an integer in [1, {sets}] (distinct {what} of {n} training episodes)"
    check(q.candidates is None or q.candidates <= sets, "query.candidates", q.candidates, allowed)


HUMAN_EXTRA = ("starlette", "uvicorn")  # pyproject.toml's `human` extra: the labelling page's server


@rule("teacher.name", "human needs the `human` extra installed (pip install -e '.[human]')")
def _human_extra(cfg: RunConfig) -> None:
    if cfg.teacher.name != "human":
        return
    missing = [name for name in HUMAN_EXTRA if not _importable(name)]
    if missing:
        raise ConfigError(
            f"invalid config: teacher.name='human' needs the human extra ({', '.join(missing)} not installed): "
            "pip install -e '.[human]'"
        )


def _importable(module: str) -> bool:
    """`module` can be imported (found without importing it; a module blocked in sys.modules is not)."""
    try:
        return importlib.util.find_spec(module) is not None
    except (ImportError, ValueError):
        return False


@rule(
    "teacher.host, teacher.port",
    "with teacher=human: an address that can be bound now (checked before the log is opened)",
)
def _bindable(cfg: RunConfig) -> None:
    if cfg.teacher.name != "human":
        return
    try:
        bind_check(cfg.teacher.host, cfg.teacher.port)
    except BindError as err:
        raise ConfigError(f"invalid config: {err}") from err


# --- Derived limits on a generation's work and memory (issue 21) -------------------------------


def owed(cfg: RunConfig, train_episodes: int) -> int | None:
    """Preferences the run should have asked in all after `train_episodes` (the schedules' formulas,
    pbrl.feedback.schedule); None for early_stopping."""
    s = cfg.schedule
    if s.name == "fixed_rate":
        return math.floor(train_episodes / s.episodes_per_preference + 1e-9)
    if s.name == "anneal":
        p = s.pretrain / s.total
        return math.floor(s.total * (p + (1 - p) * (1 - 0.01 ** (train_episodes / cfg.budget.episodes))) + 1e-9)
    return None


def queries_per_generation(cfg: RunConfig) -> int:
    """The most preferences one generation can ask under the schedule."""
    s, n = cfg.schedule, cfg.episodes_per_generation
    if s.name == "fixed_rate":
        return math.floor(n / s.episodes_per_preference) + 1
    if s.name == "anneal":  # the first generation asks most: the annealer is concave in the episodes
        return owed(cfg, n)
    return s.max_per_generation


@rule(
    "schedule.episodes_per_preference",
    f"schedule=fixed_rate: at least (task.children + task.population) / {MAX_QUERIES}: at most {MAX_QUERIES} preferences per generation",
)
def _rate(cfg: RunConfig) -> None:
    s, n = cfg.schedule, cfg.episodes_per_generation
    if s.name == "fixed_rate":
        lo, hi = n / MAX_QUERIES, spec(ScheduleConfig, "episodes_per_preference").max
        allowed = (
            f"a number in [{lo:g}, {hi:g}]: at most {MAX_QUERIES} preferences per generation of {n} training episodes"
        )
        check(s.episodes_per_preference >= lo, "schedule.episodes_per_preference", s.episodes_per_preference, allowed)


@rule(
    "schedule.total, schedule.pretrain",
    f"at most {MAX_QUERIES} preferences in a generation (schedule=anneal asks most in the first)",
)
def _queries(cfg: RunConfig) -> None:
    s, queries = cfg.schedule, queries_per_generation(cfg)
    allowed = f"at most {MAX_QUERIES} preferences in a generation; anneal's first generation would ask {queries} (budget.episodes={cfg.budget.episodes})"
    check(queries <= MAX_QUERIES, "schedule.total, schedule.pretrain", f"{s.total}, {s.pretrain}", allowed)


@rule(
    "train.steps_per_generation, train.steps_per_preference",
    f"at most {MAX_TRAIN_STEPS} training steps in a generation: steps_per_generation + steps_per_preference x the most preferences it can ask",
)
def _train_steps(cfg: RunConfig) -> None:
    t, queries = cfg.train, queries_per_generation(cfg)
    steps = t.steps_per_generation + t.steps_per_preference * queries
    allowed = f"at most {MAX_TRAIN_STEPS} training steps in a generation (steps_per_generation + steps_per_preference x up to {queries} preferences)"
    check(
        steps <= MAX_TRAIN_STEPS,
        "train.steps_per_generation, train.steps_per_preference",
        f"{t.steps_per_generation}, {t.steps_per_preference}",
        allowed,
    )


@rule(
    "query.candidates, query.name",
    f"an integer when null would score more than {MAX_CANDIDATES} pairs (a query method other than uniform)",
)
def _all_pairs(cfg: RunConfig) -> None:
    q, n = cfg.query, cfg.episodes_per_generation
    if q.name != "uniform" and q.candidates is None:
        pairs = n * (n - 1) // 2
        allowed = f"an integer in [1, {MAX_CANDIDATES:g}]: null scores all {pairs} pairs"
        check(pairs <= MAX_CANDIDATES, "query.candidates", None, allowed)


def _episode_keys(cfg: RunConfig) -> str:
    return "task.population, task.children, eval.n_best" + (", task.max_steps" if cfg.task.env_id else "")


@rule(
    "task.population, task.children, eval.n_best, task.max_steps",
    f"at most {MAX_STEPS} episode steps per generation (training and eval episodes)",
    sized=True,
)
def _episode_steps(cfg: RunConfig, task: TaskEnv) -> None:
    n = cfg.episodes_per_generation + cfg.eval.n_best
    check(
        n * task.steps <= MAX_STEPS,
        _episode_keys(cfg),
        f"{n} episodes of {task.steps} steps",
        f"at most {MAX_STEPS} episode steps per generation",
    )


@rule(
    "task.history, task.hidden, task.population, task.children, eval.n_best, task.max_steps",
    f"at most {MAX_POLICY_MACS} policy multiply-adds per generation",
    sized=True,
)
def _policy_macs(cfg: RunConfig, task: TaskEnv) -> None:
    n = cfg.episodes_per_generation + cfg.eval.n_best
    widths = [cfg.history * task.obs_dim, *cfg.task.hidden, task.act_dim]
    params = sum(a * b + b for a, b in zip(widths, widths[1:]))
    keys = "task.history, task.hidden, " + _episode_keys(cfg)
    value = f"{params} policy parameters x {n * task.steps} steps"
    check(
        params * n * task.steps <= MAX_POLICY_MACS,
        keys,
        value,
        f"at most {MAX_POLICY_MACS} policy multiply-adds per generation",
    )


@rule(
    "train.batch_size, model.ensemble, task.return_model, task.reward_model",
    f"at most {MAX_MODEL_FLOATS} floats of activations in one model forward: ensemble x channels x max(episodes per generation, 2 x batch_size) x (steps + causal padding) x 2 x levels",
    sized=True,
)
def _model_floats(cfg: RunConfig, task: TaskEnv) -> None:
    m = cfg.model_spec
    if m is None:
        return
    pad = (m.kernel_size - 1) * 2 ** (m.levels - 1)  # the causal padding of the widest dilation
    sequences = max(cfg.episodes_per_generation, 2 * cfg.train.batch_size)
    floats = cfg.model.ensemble * m.channels * sequences * (task.steps + pad) * 2 * m.levels
    check(
        floats <= MAX_MODEL_FLOATS,
        f"train.batch_size, model.ensemble, task.{cfg.condition.model}",
        f"{cfg.train.batch_size}, {cfg.model.ensemble}, {m.channels} channels x {m.levels} levels x kernel {m.kernel_size}",
        f"at most {MAX_MODEL_FLOATS} floats of activations in one model forward (here {floats}: ensemble x channels x "
        f"max(episodes per generation, 2 x batch_size) x (steps + padding {pad}) x 2 x levels)",
    )
