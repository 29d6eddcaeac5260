"""The allowed values of the configuration's string keys: the one place that lists them, torch-free, so
that the schema (pbrl.config.schema) and the code that acts on them (pbrl.models.tcn, model_input, ...)
import the same tuple."""

INITS = ("normal_0.01", "cited_code")  # model.init: how the TCN's weights start (pbrl.models.tcn)
MODEL_INPUTS = (
    "paper",
    "obs_action",
)  # model.input: which observation each action is paired with (pbrl.models.model_input)
TEACHERS = ("oracle", "stochastic", "myopic", "mistake", "skip", "equal", "graded", "human")  # conf/teacher/ presets
QUERIES = ("uniform", "disagreement", "entropy")
SCHEDULES = ("early_stopping", "fixed_rate", "anneal")
VECTOR_MODES = ("sync", "async")
CONDITIONS = ("return_model", "reward_model", "true_return", "no_memory")
SELECTIONS = ("model", "true_return")
MODEL_VARIANTS = ("return_model", "reward_model")
RANKING_LOSSES = ("plackett_luce", "pairwise")
COMPRESSIONS = ("zstd", "lz4", "none")
LIVE = ("off", "rerun")
