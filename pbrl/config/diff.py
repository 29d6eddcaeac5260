"""Configs compared key by key: what a resume, a reused job folder and a human teacher's earlier
logs must agree on."""

from __future__ import annotations

import json


def flatten(tree: dict, prefix: str = "") -> dict:
    """A nested config as dotted keys: {"task": {"name": "x"}} -> {"task.name": "x"}."""
    out = {}
    for k, v in tree.items():
        if isinstance(v, dict):
            out.update(flatten(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = v
    return out


def comparable_config(config: dict) -> str:
    """The config as compared on resume: everything but what cannot change a result."""
    config = json.loads(json.dumps(config))
    for key in ("progress", "live", "live_addr"):  # the live view never changes the log (tested)
        config.get("log", {}).pop(key, None)
    for key in ("host", "port"):  # where the labelling page is served: a resume may use another port
        config.get("teacher", {}).pop(key, None)
    config.pop("checkpoint", None)
    return json.dumps(config, sort_keys=True)


def config_diff(a: dict, b: dict) -> list[str]:
    """The dotted keys whose values differ between two configs, as compared on resume."""
    fa, fb = flatten(json.loads(comparable_config(a))), flatten(json.loads(comparable_config(b)))
    return sorted(k for k in fa.keys() | fb.keys() if fa.get(k) != fb.get(k))
