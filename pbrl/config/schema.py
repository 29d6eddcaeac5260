"""The typed run configuration: every key with its default, allowed values and meaning, declared once
(`pbrl.config.keys.key`). Hydra composes it in `pipelines/`; pbrl only sees these dataclasses.
Rules that tie keys together are in pbrl.config.rules."""

from __future__ import annotations

from dataclasses import dataclass

from pbrl.config.choices import (
    COMPRESSIONS,
    CONDITIONS,
    INITS,
    LIVE,
    MODEL_INPUTS,
    MODEL_VARIANTS,
    QUERIES,
    RANKING_LOSSES,
    SCHEDULES,
    SELECTIONS,
    TEACHERS,
    VECTOR_MODES,
)
from pbrl.config.keys import key, section

FLOAT32_MAX = 3.4028234663852886e38  # numpy.finfo(numpy.float32).max: every float key fits the float32 torch holds
TIMEOUT_MAX_S = 1e9  # about 31 years: below threading.TIMEOUT_MAX, which a longer wait overflows
SEED_MAX = 2**63 - 1  # seeds are int64 wherever they are held (analysis tables, Parquet exports)


def _live_addr(addr: str) -> bool:
    return addr == "spawn" or addr.endswith(".rrd") or addr.startswith(("rerun://", "rerun+http://", "rerun+https://"))


@dataclass
class ModelSpecConfig:
    """Size of one TCN (Table 1)."""

    channels: int = key(4, doc="neurons (channels) per layer, C", min=1, max=1024)
    levels: int = key(2, doc="temporal blocks L; block i has dilation 2^i", min=1, max=16)
    kernel_size: int = key(7, doc="K; 1 makes every output see one step only: the reward model", min=1, max=256)


@dataclass
class TaskConfig:
    """One task with its Table 1 hyperparameters (or, for a gymnasium env, our own): a built-in task
    (`pbrl.tasks.registry.BUILTIN`), or with `env_id` set any registered gymnasium env (`task=gym`)."""

    name: str = key(
        "copy_memory",
        doc="a built-in task (copy_memory, pendulum_xy), or, with env_id set, the task's name in logs, run folders and figure panels",
        path=True,
    )
    env_id: str = key(
        "",
        doc='any registered gymnasium id (task=gym; popgym-... ids import POPGym first); "" for the built-ins',
    )
    observe: list[int] | None = key(
        None,
        doc="the indices of the env's observation vector the policy and the model see (null: all; a Discrete observation is one-hot first); gymnasium envs only",
        null="all",
        length=(1, None),
        distinct=True,
        min=0,
    )
    max_steps: int | None = key(
        None,
        doc="the episode's time limit (null: the env's registered one); gymnasium envs only",
        null="the env's own limit",
        min=1,
        max=100_000,
    )
    vector: str = key(
        "sync",
        doc="gymnasium's SyncVectorEnv (sync) or AsyncVectorEnv (async, a process per sub-env)",
        choices=VECTOR_MODES,
    )
    history: int = key(4, doc="policy history length H: the policy sees the last H observations", min=1, max=1024)
    hidden: list[int] = key(
        factory=lambda: [16, 16], doc="the policy MLP's hidden layer widths", length=(1, 16), min=1, max=4096
    )
    sigma: float = key(0.03, doc="mutation standard deviation", gt=0, max=FLOAT32_MAX)
    population: int = key(16, doc="parents kept each generation (each plays one training episode)", min=1, max=4096)
    children: int = key(
        16,
        doc="children made each generation: copies of uniformly drawn parents plus N(0, sigma^2) noise",
        min=1,
        max=4096,
    )
    return_model: ModelSpecConfig = section(ModelSpecConfig, "the return model's size")
    reward_model: ModelSpecConfig = section(lambda: ModelSpecConfig(10, 2, 1), "the reward model's size")
    return_scale: float = key(
        1.0,
        doc="typical spread of returns within a generation (teacher.return_scale's default)",
        gt=0,
        max=FLOAT32_MAX,
    )
    skip_below: float | None = key(
        None,
        doc="the skip teacher's threshold for this task (conf/teacher/skip.yaml)",
        null="none",
        min=-FLOAT32_MAX,
        max=FLOAT32_MAX,
    )
    question: str = key(
        "Which episode is better?",
        doc="what a person labelling by hand is asked (teacher=human, analysis.label)",
    )


@dataclass
class ConditionConfig:
    """One experimental condition of section 4.2 (set with `condition=`)."""

    name: str = key(
        "return_model", doc="the condition's name in logs, run folders and figures", choices=CONDITIONS, path=True
    )
    selection: str = key(
        "model",
        doc="what the GA selects on: model (the predicted return) or true_return",
        choices=SELECTIONS,
    )
    model: str | None = key(
        "return_model",
        doc="which of the task's TCN sizes is trained; null without a model",
        choices=MODEL_VARIANTS,
        null="no model",
    )
    history: int | None = key(
        None,
        doc="overrides the task's history length (1: the memoryless policy); null keeps it",
        null="task.history",
        min=1,
        max=1024,
    )


@dataclass
class ModelConfig:
    """How the task's TCN starts and trains (README, "Choices"; the sizes are in the task)."""

    input: str = key(
        "paper",
        doc="which observation each action is paired with (pbrl.models.model_input): paper (T + 1 steps, "
        "x_0 = (O_0, 0), x_t = (O_t, A_{t-1}): the trajectory of the paper's section 2.1, final observation "
        "included) or obs_action (T steps, x_t = (O_t, A_t): pbrl's input before log schema version 3)",
        choices=MODEL_INPUTS,
    )
    init: str = key(
        "normal_0.01",
        doc="normal_0.01: every convolution and head weight N(0, 0.01); cited_code: what Bai et al.'s code "
        "effectively does (PyTorch's default for the weight-normed convolutions, N(0, 0.01) for the 1x1 "
        "downsample and the head)",
        choices=INITS,
        path=True,
    )
    dropout: float = key(0.0, doc="dropout probability after each ReLU of a block, training steps only", min=0, lt=1)
    ensemble: int = key(
        1, doc="K members run as one batched model; selection uses their mean predicted return", min=1, max=64
    )


@dataclass
class BudgetConfig:
    """How long a run is."""

    episodes: int = key(
        100_000, doc="training episodes (children + parents); eval episodes not counted", min=1, max=10**9
    )


@dataclass
class ModelTrainConfig:
    """Bradley-Terry training of the return model on minibatches from the preference buffer."""

    lr: float = key(3e-3, doc="Adam's learning rate", gt=0, max=FLOAT32_MAX)
    batch_size: int = key(16, doc="preference pairs per minibatch, drawn uniformly with replacement", min=1, max=65_536)
    steps_per_generation: int = key(
        0, doc="gradient steps in every training round, whatever was asked", min=0, max=100_000
    )
    steps_per_preference: int = key(
        1,
        doc="gradient steps in a round per preference asked in it (added to steps_per_generation)",
        min=0,
        max=1000,
    )
    label_noise: float = key(0.0, doc="eps_n: P(a > b) = eps_n / 2 + (1 - eps_n) sigmoid(G_a - G_b)", min=0, lt=1)
    ranking_loss: str = key(
        "plackett_luce",
        doc="query.k > 2: plackett_luce (the ranking's likelihood) | pairwise (its implied pairs)",
        choices=RANKING_LOSSES,
    )


@dataclass
class TeacherConfig:
    """Who answers the queries: the synthetic teacher's B-Pref knobs (pbrl/feedback/teacher.py), applied in
    the order gamma, skip_below, beta, eps_mistake, eps_equal; or, with name `human`, a person on
    the local labelling page (pbrl/feedback/human)."""

    name: str = key(
        "oracle",
        doc="the preset's name (conf/teacher/); human: a person on the labelling page",
        choices=TEACHERS,
        path=True,
    )
    gamma: float = key(
        1.0,
        doc="discount of the judged return G = sum_t gamma^(T-t) r_t (the last step weighs 1)",
        gt=0,
        max=1.0,
    )
    skip_below: float | None = key(
        None,
        doc="no answer (label skip) when both returns are below this; null: never",
        null="never",
        min=-FLOAT32_MAX,
        max=FLOAT32_MAX,
    )
    beta: float = key(
        float("inf"),
        doc="rationality: P(a preferred) = sigmoid(beta (G_a - G_b) / s); inf: the higher G wins",
        gt=0,
        max=FLOAT32_MAX,
        inf="the teacher always prefers the higher return",
    )
    return_scale: float | None = key(
        None,
        doc="s, the unit of return differences; null: task.return_scale",
        null="task.return_scale",
        gt=0,
        max=FLOAT32_MAX,
    )
    eps_mistake: float = key(0.0, doc="probability that first and second are swapped (ties are not)", min=0, max=1.0)
    eps_equal: float = key(0.0, doc="a tie if |G_a - G_b| < eps_equal * s", min=0, max=FLOAT32_MAX)
    grades: list[float] = key(
        factory=list,
        doc="Graded pairs (pbrl/feedback/grades.py): ascending thresholds, in units of return_scale, on the judged "
        'return difference: below the first an answer is "equal", then each threshold passed is one '
        "grade stronger (1 to 3 of them: better / much better / slightly better first). [] = no grades.",
        length=(0, 3),
        increasing=True,
        min=0,
        max=FLOAT32_MAX,
    )
    host: str = key(
        "127.0.0.1",
        doc="teacher=human: where the labelling page is served",
        test=lambda host: isinstance(host, str) and bool(host.strip()),
        allowed="a host name or IP address to serve the labelling page on",
    )
    port: int = key(
        0, doc="teacher=human: the page's port; 0: any free port", min=0, max=65535, note="(0: any free port)"
    )
    timeout_s: float | None = key(
        None,
        doc="teacher=human: seconds a query may wait unanswered before it counts as skip; null: forever",
        null="wait forever",
        gt=0,
        max=TIMEOUT_MAX_S,
    )
    labeler: str = key(
        "",
        doc="teacher=human: the name recorded when the page gives none",
        test=lambda name: len(name) <= 200,
        allowed="a name of at most 200 characters",
    )


@dataclass
class QueryConfig:
    """Which pairs are asked (pbrl/feedback/query.py)."""

    name: str = key(
        "uniform",
        doc="uniform (two distinct training episodes), disagreement or entropy (need model.ensemble >= 2)",
        choices=QUERIES,
        path=True,
    )
    candidates: int | None = key(
        None,
        doc="distinct pairs of the generation's training episodes that a query method scores; null: all",
        null="all",
        min=1,
        max=10**6,
    )
    k: int = key(
        2,
        doc="episodes per query: 2 = a pair (the paper); k > 2 = a ranking of k episodes (docs/feedback.md)",
        min=2,
        max=8192,
    )
    top: int | None = key(
        None,
        doc="k > 2: the teacher ranks only its best `top` episodes (null: all k)",
        null="a full ranking",
        min=1,
        max=8191,
    )


@dataclass
class ScheduleConfig:
    """How many preferences are asked (pbrl/feedback/schedule.py)."""

    name: str = key("early_stopping", doc="early_stopping, fixed_rate or anneal", choices=SCHEDULES, path=True)
    patience: int = key(
        2,
        doc="early_stopping: stop asking once this many fresh preferences in a row were predicted right",
        min=1,
        max=10_000,
    )
    max_per_generation: int = key(
        16, doc="early_stopping: at most this many preferences per generation", min=1, max=10_000
    )
    episodes_per_preference: float = key(
        14.0, doc="fixed_rate: one preference per this many training episodes", gt=0, max=1e9
    )
    total: int = key(1000, doc="anneal: preferences over the whole budget", min=1, max=10**7)
    pretrain: int = key(32, doc="anneal: preferences asked at once in the first generation", min=0, max=10_000)


@dataclass
class EvalConfig:
    """How the mean-of-best-8 is measured."""

    n_best: int = key(8, doc="policies re-run on fresh episodes after each generation", min=1, max=4096)


@dataclass
class LogConfig:
    """What the run writes besides its MCAP log's records, and how."""

    chunk_size: int = key(
        1 << 20,
        doc="bytes per MCAP chunk before it is closed (also closed every generation); a chunk is held in memory until it is written",
        min=1024,
        max=1 << 30,
    )
    compression: str = key("zstd", doc="the MCAP chunks' compression", choices=COMPRESSIONS)
    progress: bool = key(True, doc="a progress bar on the terminal")
    live: str = key(
        "off",
        doc="`rerun`: stream metrics and eval episodes to a Rerun viewer while training (pbrl.viz.live)",
        choices=LIVE,
    )
    live_addr: str = key(
        "spawn",
        doc="spawn | rerun+http://HOST:PORT/proxy | PATH.rrd",
        test=_live_addr,
        allowed="spawn, rerun+http://HOST:PORT/proxy, or a path ending in .rrd",
    )
    artifacts: bool = key(
        True,
        doc="keep population, best policy and model in the log at checkpoints and the end (pbrl.job.artifacts)",
    )


@dataclass
class CheckpointConfig:
    """Checkpoints for resuming."""

    every: int = key(200, doc="generations between checkpoints (and one at SIGTERM / Ctrl-C / a failure)", min=1)


@dataclass
class RunConfig:
    """One run: the task, the condition and everything else."""

    seed: int = key(
        0,
        doc="decides everything: the named random streams are derived from it (pbrl/rng.py)",
        min=0,
        max=SEED_MAX,
        note="(2**63 - 1: int64, as analysis holds seeds)",
    )
    threads: int = key(
        1, doc="torch intra-op threads; 1 so that parallel jobs do not oversubscribe cores", min=1, max=256
    )
    task: TaskConfig = section(TaskConfig, "the task")
    condition: ConditionConfig = section(ConditionConfig, "the condition")
    budget: BudgetConfig = section(BudgetConfig, "the budget")
    model: ModelConfig = section(ModelConfig, "the model")
    train: ModelTrainConfig = section(ModelTrainConfig, "the model's training")
    teacher: TeacherConfig = section(TeacherConfig, "the teacher")
    query: QueryConfig = section(QueryConfig, "the query")
    schedule: ScheduleConfig = section(ScheduleConfig, "the schedule")
    eval: EvalConfig = section(EvalConfig, "the evaluation")
    log: LogConfig = section(LogConfig, "the log")
    checkpoint: CheckpointConfig = section(CheckpointConfig, "the checkpoints")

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
