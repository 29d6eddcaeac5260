"""Which runs are pooled: only seeds. Runs whose configs differ in any setting other than `seed`
are separate groups, each with its own line in every figure and its own row in every table.

A run's settings are its config (the log's metadata `config`), flattened to dotted keys, without
the keys that only say how a run is executed and logged (`EXECUTION`: they do not change a
single record of the log, which the tests of those keys check). Keys a log lacks (an older
version) take the config schema's default (`pbrl.config.RunConfig`). Within each task, every
key whose value differs between the task's runs splits them (so the groups are exactly the
distinct settings); the task itself is a figure's panel.

The label of a group is its condition, followed by `key=value` for each key that differs among the
task's runs of that condition; keys that only follow the condition (its `condition.*` keys in the
paper's grid) are left out. So the paper grid's groups are its conditions, named as before, and
two groups never share a label.
"""

from __future__ import annotations

import dataclasses
import json
from collections import defaultdict

# Keys that do not change a run's records (`seed` is what a group pools over).
EXECUTION = ("seed", "log.", "checkpoint.", "teacher.host", "teacher.port")
SEPARATOR = " · "
# Keys that change nothing unless another key has a value: (key, the key it depends on, the values
# under which it is used). Elsewhere the run never reads them, so they do not separate groups.
USED_ONLY_WHEN = (
    ("schedule.episodes_per_preference", "schedule.name", ('"fixed_rate"',)),
    ("teacher.timeout_s", "teacher.name", ('"human"',)),
    ("teacher.labeler", "teacher.name", ('"human"',)),
)


def flatten(config: dict, prefix: str = "") -> dict[str, str]:
    """{dotted key: value as JSON text} of a nested config."""
    out = {}
    for key, value in config.items():
        if isinstance(value, dict):
            out.update(flatten(value, f"{prefix}{key}."))
        else:
            out[f"{prefix}{key}"] = json.dumps(value, sort_keys=True, default=str)
    return out


def _defaults() -> dict[str, str]:
    from pbrl.config import RunConfig

    return flatten(dataclasses.asdict(RunConfig()))


def settings(config: dict, defaults: dict[str, str] | None = None) -> dict[str, str]:
    """A run's settings: its flattened config without EXECUTION keys, the schema's defaults filled in."""
    flat = {**(defaults if defaults is not None else _defaults()), **flatten(config)}
    unused = {k for k, on, values in USED_ONLY_WHEN if flat.get(on) not in values}
    return {
        k: v
        for k, v in flat.items()
        if not (k in EXECUTION or k in unused or k.startswith(tuple(e for e in EXECUTION if e.endswith("."))))
    }


def _shown(value: str) -> str:
    try:
        v = json.loads(value)
    except ValueError:
        return value
    return v if isinstance(v, str) else json.dumps(v)


def assign(runs: dict[str, tuple[str, str, dict]]) -> dict[str, str]:
    """{run: group label} for {run: (task, condition, config)}.

    Two runs of a task get the same label exactly when their settings are equal."""
    defaults = _defaults()
    by_task: dict[str, list[str]] = defaultdict(list)
    flat = {}
    for run, (task, _, config) in runs.items():
        by_task[task].append(run)
        flat[run] = settings(config, defaults)
    labels = {}
    for members in by_task.values():
        keys = sorted(set().union(*(flat[r] for r in members)))
        varying = [k for k in keys if len({flat[r].get(k) for r in members}) > 1]
        by_condition: dict[str, list[str]] = defaultdict(list)
        for r in members:
            by_condition[runs[r][1]].append(r)
        for condition, same in by_condition.items():
            shown = [k for k in varying if k != "condition.name" and len({flat[r].get(k) for r in same}) > 1]
            for r in same:
                parts = [f"{k}={_shown(flat[r].get(k, 'null'))}" for k in shown]
                labels[r] = condition + (SEPARATOR + ", ".join(parts) if parts else "")
    return labels


def of_runs(runs) -> dict[str, str]:
    """{run name: group label} for loaded runs (`analysis.tables.load.Run`)."""
    return assign({r.run: (r.metadata["task"], r.metadata["condition"], r.config) for r in runs})
