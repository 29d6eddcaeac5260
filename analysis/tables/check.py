"""Every record checked against what pbrl's writer can produce, before any number is made of it.

A log (or a labels file, or a cached table) whose records could not have come from pbrl is altered:
`Altered` names the first failing field, and the loader turns it into the `LogError` that keeps
the log out of the numbers (`analysis.tables.load`). The checks:

    config       the metadata's `config` builds a `pbrl.config.RunConfig` that `pbrl.config.validate`
                 accepts (sections are sections, every key of a current log present, no unknown key),
                 and `task`, `condition`, `seed` say what it says
    episodes     role is child | parent | eval; indices distinct
    preferences  label, oracle_label and source are their enums; grade within 0 .. len(teacher.grades);
                 the two episodes distinct and within the run (when its episodes were read)
    rankings     label ranked | skip; every list of the run's query.k; order a set of distinct
                 positions (all k, or at least query.top of them), groups as long, 0-based and
                 consecutive; oracle_order a permutation; top the run's query.top; episodes within the run
    models       decision one of the schedules'
    labels       label, oracle_label, run_label and pairs their enums; the two episodes distinct

and, for a whole log (a `LogError` naming it): `metadata` (every key the analysis reads, a version
it reads, a seed within int64), `returns` (each episode's stored true_return the float64 sum of its
stored rewards) and `records` (the record checks above).
"""

from __future__ import annotations

import dataclasses
import json
import typing
from pathlib import Path

import numpy as np
import pandas as pd

from pbrl.log import schema
from pbrl.log.reader import LogError

LABELS = ("first", "second", "tie", "skip")
ORACLE = ("first", "second", "tie")
SOURCES = ("synthetic", "human")
ROLES = ("child", "parent", "eval")
RANKED = ("ranked", "skip")
DECISIONS = ("patience", "max_per_generation", "fixed_rate", "anneal", "")
PAIRS = ("queries", "random")
# Config keys a schema-4 log may lack (added after schema 4 came out): their default is what the run used.
ADDED_IN_SCHEMA_4 = ("model.input",)


class Altered(ValueError):
    """A record no pbrl writer produces; the message names the field."""


def config(metadata: dict[str, str], version: str):
    """The run's RunConfig from its metadata, validated; Altered naming the first bad key."""
    from pbrl.config import ConfigError, RunConfig, validate

    try:
        raw = json.loads(metadata["config"])
    except (ValueError, TypeError) as err:
        raise Altered(f"config is not JSON ({err})") from None
    strict = version == schema.SCHEMA_VERSION
    cfg = _build(RunConfig, raw, "", strict)
    try:
        validate(cfg)
    except ConfigError as err:
        raise Altered(f"config: {err}") from None
    except Exception as err:  # a value of the wrong type deep in a rule
        raise Altered(f"config: {type(err).__name__}: {err}") from None
    for name, value in (("task", cfg.task.name), ("condition", cfg.condition.name), ("seed", str(cfg.seed))):
        if metadata.get(name) != value:
            raise Altered(f"metadata {name}={metadata.get(name)!r} but its config says {value!r}")
    return cfg


def _build(cls, raw, prefix: str, strict: bool):
    """cls from a JSON object: sections must be objects; a missing key is altered in a current log
    (an older one takes the default, which is what it ran with); unknown keys are altered there too."""
    if not isinstance(raw, dict):
        raise Altered(f"config: {prefix.rstrip('.') or 'the config'} is {raw!r}, not a section")
    hints = typing.get_type_hints(cls)
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(raw) - names)
    if strict and unknown:
        raise Altered(f"config: unknown key {prefix}{unknown[0]}")
    values = {}
    for f in dataclasses.fields(cls):
        name = f"{prefix}{f.name}"
        section = _section(hints[f.name])
        if f.name not in raw:
            if strict and name not in ADDED_IN_SCHEMA_4:
                raise Altered(f"config: {name} is missing")
            continue
        value = raw[f.name]
        if section is not None and value is not None:
            value = _build(section, value, f"{name}.", strict)
        elif section is not None and value is None and not _optional(hints[f.name]):
            raise Altered(f"config: {name} is null, not a section")
        values[f.name] = value
    try:
        return cls(**values)
    except (TypeError, ValueError) as err:
        raise Altered(f"config: {prefix.rstrip('.')}: {err}") from None


def _section(hint):
    for arg in (hint, *typing.get_args(hint)):
        if dataclasses.is_dataclass(arg):
            return arg
    return None


def _optional(hint) -> bool:
    return type(None) in typing.get_args(hint)


def _value(v):
    return v.item() if isinstance(v, np.generic) else v


def _enum(frame: pd.DataFrame, table: str, column: str, allowed) -> None:
    if column not in frame or frame.empty:
        return
    bad = ~frame[column].astype(object).isin(allowed)
    if bad.any():
        i = int(np.flatnonzero(bad.to_numpy())[0])
        raise Altered(f"{table} row {i}: {column}={_value(frame[column].iloc[i])!r}, not one of {', '.join(allowed)}")


def _first(bad: np.ndarray, frame: pd.DataFrame, table: str, what: str, columns: tuple[str, ...]) -> None:
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        shown = ", ".join(f"{c}={_value(frame[c].iloc[i])!r}" for c in columns)
        raise Altered(f"{table} row {i}: {shown}: {what}")


def tables(cfg, frames: dict[str, pd.DataFrame]) -> None:
    """Altered naming the first record of `frames` (load's tables) that pbrl's writer cannot produce."""
    episodes = frames.get("episodes")
    n_episodes = None
    if episodes is not None:
        _enum(episodes, "episodes", "role", ROLES)
        index = episodes["episode"].to_numpy()
        _first(
            pd.Series(index).duplicated().to_numpy(),
            episodes,
            "episodes",
            "a second episode of that index",
            ("episode",),
        )
        n_episodes = int(index.max()) + 1 if len(index) else 0
    if "preferences" in frames:
        _preferences(cfg, frames["preferences"], n_episodes)
    if "rankings" in frames:
        _rankings(cfg, frames["rankings"], n_episodes)
    if "models" in frames:
        _enum(frames["models"], "models", "decision", DECISIONS)


def _preferences(cfg, frame: pd.DataFrame, n_episodes: int | None) -> None:
    t = "preferences"
    _enum(frame, t, "label", LABELS)
    _enum(frame, t, "oracle_label", ORACLE)
    _enum(frame, t, "source", SOURCES)
    grades = len(cfg.teacher.grades or ())
    g = frame["grade"].to_numpy()
    _first((g < 0) | (g > grades), frame, t, f"not within the run's grades 0 .. {grades}", ("grade",))
    a, b = frame["episode_a"].to_numpy(), frame["episode_b"].to_numpy()
    _first(a == b, frame, t, "the same episode twice", ("episode_a", "episode_b"))
    if n_episodes is not None:
        outside = (a < 0) | (b < 0) | (a >= n_episodes) | (b >= n_episodes)
        _first(outside, frame, t, f"not within the run's {n_episodes} episodes", ("episode_a", "episode_b"))


def _rankings(cfg, frame: pd.DataFrame, n_episodes: int | None) -> None:
    t = "rankings"
    _enum(frame, t, "label", RANKED)
    _enum(frame, t, "source", SOURCES)
    k, top = cfg.query.k, cfg.query.top or 0
    for i, row in enumerate(frame.itertuples(index=False)):
        problem = _ranking_problem(row, k, top, n_episodes)
        if problem:
            raise Altered(f"{t} row {i} (query {row.preference}): {problem}")


def _ranking_problem(row, k: int, top: int, n_episodes: int | None) -> str:
    """What makes one /ranking record impossible for a run of query.k=k, query.top=top; "" if nothing."""
    for name in ("episodes", "returns", "predicted", "oracle_order", "oracle_groups"):
        if len(getattr(row, name)) != k:
            return f"{name} holds {len(getattr(row, name))} values, the run ranks {k}"
    if row.top != top:
        return f"top={row.top}, the run asked for {top}"
    if sorted(row.oracle_order) != list(range(k)):
        return f"oracle_order={list(row.oracle_order)} is not a permutation of 0 .. {k - 1}"
    if len(set(row.episodes)) != k or (n_episodes is not None and max(row.episodes) >= n_episodes):
        return f"episodes={list(row.episodes)}: not {k} distinct episodes of the run"
    order, groups = list(row.order), list(row.groups)
    if row.label == "skip":
        return "" if not order and not groups else f"a skip with order={order}"
    if len(set(order)) != len(order) or any(p >= k for p in order):
        return f"order={order} is not distinct positions of 0 .. {k - 1}"
    if len(order) != k and not (top and min(top, k) <= len(order) <= k):
        return f"order ranks {len(order)} of {k} positions" + (f" (top {top})" if top else "")
    if len(groups) != len(order):
        return f"groups holds {len(groups)} values, order {len(order)}"
    if groups and (groups[0] != 0 or any(b - a not in (0, 1) for a, b in zip(groups, groups[1:]))):
        return f"groups={groups} are not consecutive tie groups from 0"
    return ""


def labels(frame: pd.DataFrame) -> None:
    """Altered naming the first /label record of a labels file that analysis.label cannot write."""
    t = "labels"
    _enum(frame, t, "label", LABELS)
    _enum(frame, t, "oracle_label", ORACLE)
    _enum(frame, t, "run_label", (*LABELS, ""))
    _enum(frame, t, "pairs", PAIRS)
    if not frame.empty:
        _first(
            frame["episode_a"].to_numpy() == frame["episode_b"].to_numpy(),
            frame,
            t,
            "the same episode twice",
            ("episode_a", "episode_b"),
        )


# -- the log-level checks: metadata, stored returns, records (LogError naming the log) ------------
# The metadata versions the analysis reads; older logs lack fields (schema.missing_fields; 1 and 2
# also /episode.final_observation).
READABLE_VERSIONS = ("1", "2", "3", schema.SCHEMA_VERSION)
# The metadata keys the analysis reads; a log without them is not one it understands.
REQUIRED_METADATA = ("schema_version", "task", "condition", "seed", "history", "kernel_size", "config")
# Seeds are int64 columns (pbrl.config.validate keeps runs' seeds in [0, SEED_MAX]).
SEED_MIN, SEED_MAX = -(2**63), 2**63 - 1
RETURN_TOLERANCE = 1e-9  # relative to the sum of |r|: far above float64 rounding in any summation order, far below any edit that matters


def returns(path: Path, rows: list[tuple], fields: list[str], sums: list[tuple[float, float]]) -> None:
    """LogError naming the first episode whose stored true_return is not the float64 sum of its stored
    rewards (within RETURN_TOLERANCE of their magnitudes; NaN and infinities must match exactly).
    rows: the /episode rows as read (`fields` order); sums: per row, (sum of rewards, sum of |rewards|)."""
    if not rows:
        return
    at = fields.index("true_return")  # once, not per row: a paper-budget run logs 125,000 episodes
    stored = np.fromiter((r[at] for r in rows), np.float64, len(rows))
    total, size = (np.array(x, dtype=np.float64) for x in zip(*sums))
    with np.errstate(invalid="ignore"):
        ok = np.abs(stored - total) <= RETURN_TOLERANCE * size
    ok |= (stored == total) | (np.isnan(stored) & np.isnan(total))
    if not ok.all():
        i = int(np.flatnonzero(~ok)[0])
        episode, generation = rows[i][fields.index("episode")], rows[i][fields.index("generation")]
        raise LogError(
            f"{path}: altered log: episode {episode} (generation {generation}) stores true_return {float(stored[i])!r} "
            f"but its rewards sum to {float(total[i])!r}; {int((~ok).sum())} episode(s) disagree"
        )


def metadata(path: Path, metadata: dict[str, str]) -> None:
    """LogError unless the log's metadata holds every key the analysis reads, in a version it reads,
    with a seed that fits int64."""
    missing = [k for k in REQUIRED_METADATA if k not in metadata]
    if missing:
        raise LogError(f"{path}: pbrl metadata lacks {', '.join(missing)}; schema mismatch")
    if metadata["schema_version"] not in READABLE_VERSIONS:
        raise LogError(
            f"{path}: schema version {metadata['schema_version']!r}, this analysis reads {', '.join(map(repr, READABLE_VERSIONS))}; schema mismatch"
        )
    try:
        seed = int(metadata["seed"])
        int(metadata["history"]), int(metadata["kernel_size"] or 0)
        json.loads(metadata["config"])["task"]
    except (ValueError, TypeError, KeyError) as err:
        raise LogError(f"{path}: unreadable pbrl metadata ({type(err).__name__}: {err}); schema mismatch") from err
    if not SEED_MIN <= seed <= SEED_MAX:
        raise LogError(
            f"{path}: seed {seed} is outside int64 [{SEED_MIN}, {SEED_MAX}], which is what analysis holds seeds as"
        )


def records(path: Path, metadata: dict[str, str], frames: dict[str, pd.DataFrame]) -> None:
    """LogError naming the log and the first field no pbrl writer produces (`tables`)."""
    try:
        tables(config(metadata, metadata["schema_version"]), frames)
    except Altered as err:
        raise LogError(f"{path}: altered log: {err}") from None
