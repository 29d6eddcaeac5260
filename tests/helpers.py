"""Test helpers: compose the real Hydra configs; read a log's messages as plain dicts; write a tiny log."""

from __future__ import annotations

import subprocess
from contextlib import contextmanager
from pathlib import Path

import pytest
from google.protobuf.json_format import MessageToDict
from hydra import compose, initialize_config_dir

from pbrl.config import RunConfig
from pbrl.log.reader import LogScan, iter_log
from pipelines.config_store import register
from pipelines.train import to_run_config

CONF = Path(__file__).resolve().parents[1] / "conf"


def compose_run(overrides: list[str] | None = None) -> RunConfig:
    """The RunConfig that `python -m pipelines.train <overrides>` would run (progress bar off)."""
    register()
    with initialize_config_dir(version_base="1.3", config_dir=str(CONF)):
        cfg = compose(config_name="train", overrides=["log.progress=false", *(overrides or [])])
    return to_run_config(cfg)


def messages(path) -> tuple[LogScan, dict[str, list[dict]]]:
    """Every message of a log, decoded from the file's own schemas, grouped by topic.

    Fields at their default (0, "") are kept, so dicts compare field by field.
    """
    scan = LogScan(Path(path))
    out: dict[str, list[dict]] = {}
    for topic, msg, _ in iter_log(path, scan=scan):
        d = MessageToDict(
            msg,
            preserving_proto_field_name=True,
            always_print_fields_with_no_presence=True,
            unquote_int64_if_possible=True,
        )
        out.setdefault(topic, []).append(d)
    return scan, out


def write_tiny_log(
    path,
    generations: int = 3,
    close: str | None = "complete",
    *,
    episodes: int = 4,
    metadata: dict[str, str] | None = None,
    compression: str = "zstd",
):
    """A RunLog of `generations` generations of `episodes` Copy-Memory-shaped child episodes (random
    observations, returns the sums of their rewards), one chunk per generation (chunks close at each
    flush only); ended with the end record `close`, or left without a footer (a killed run) for None."""
    import math

    import numpy as np

    from pbrl.log.writer import EpisodeRecords, RunLog

    log = RunLog(path, metadata if metadata is not None else {"task": "copy_memory"}, compression=compression)
    rng = np.random.default_rng(0)
    for g in range(generations):
        obs = rng.random((episodes, 7, 1), dtype=np.float32)
        log.episodes(
            EpisodeRecords(
                first_index=episodes * g,
                generation=g,
                role="child",
                obs=obs,
                actions=obs,
                rewards=obs[..., 0],
                returns=obs[..., 0].sum(1, dtype=np.float64),
                seeds=np.arange(episodes),
                policy_ids=np.arange(episodes),
                parent_ids=np.full(episodes, -1),
                predicted=np.full(episodes, math.nan),
                signal=np.zeros(episodes),
            )
        )
        log.generation(generation=g, episodes=episodes * (g + 1), mean_best8=-1.0)
        log.flush()
    if close is not None:
        log.close(close, generations=generations)
    else:
        log._file.close()  # a killed run: no footer
    return log


class Killed(Exception):
    """Raised by `die_at_generation`'s rollout: a run stopped as a kill would stop it."""


def die_at_generation(monkeypatch, generation: int) -> None:
    """Make pbrl.loop's rollout raise Killed at `generation`'s training rollout (two rollouts a
    generation); `monkeypatch.undo()` or the test's end restores it."""
    import pbrl.loop

    rollout, calls = pbrl.loop.rollout, []

    def dying_rollout(env, spec, params, seeds, steps):
        calls.append(1)
        if len(calls) == 2 * generation + 1:
            raise Killed
        return rollout(env, spec, params, seeds, steps)

    monkeypatch.setattr(pbrl.loop, "rollout", dying_rollout)


@contextmanager
def mounted_tmpfs(path: Path, size: str):
    """A tmpfs of `size` (mount's size=, e.g. 64k) at `path`, made here; the test skips where it cannot mount (not root)."""
    path.mkdir()
    if subprocess.run(
        ["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(path)], capture_output=True
    ).returncode:
        pytest.skip("cannot mount a tmpfs here (needs root)")
    try:
        yield path
    finally:
        subprocess.run(["umount", "-l", str(path)], check=False)
