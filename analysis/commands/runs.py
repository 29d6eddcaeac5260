"""`python -m analysis.runs DIR`: one line per run found under DIR, without decoding any episode.

Columns (`COLUMNS`): path, task, condition, seed, status, generations, training_episodes,
preferences (queries asked: pairs, graded pairs and rankings), final (`analysis.metrics.final`: the mean of the logged mean-of-best-8 over the last
`--final-generations` generations), wall_s (first to last record), reason (why a log is damaged).

status:
    running      a live process holds the job directory's lock (`pbrl.job.directory.lock_holder`, where it exists)
    complete, interrupted, failed
                 the `pbrl_end` record the run wrote when it closed its log
    truncated    no end record and no live lock: a killed run (or, without the job lock, one still running)
    damaged      not readable as a pbrl log (bad magic, no metadata, a log without a summary whose
                 chunks fail their CRC), or altered: a stored schema that retypes a field, a pbrl log
                 with a zero chunk or summary CRC, a seed outside int64; with --verify also any log
                 whose chunks fail their CRC or whose episodes' stored true_return is not the sum of
                 their rewards (that needs every episode read)

A complete log is read from its summary section (counts per topic, first and last record times,
the metadata records, its CRC, the chunks' CRC fields, the stored schemas) plus its last
`/generation` messages: milliseconds, whatever its size. A log
without a summary (truncated, or still being written) is streamed once, decoding only its
`/generation` messages.
"""

from __future__ import annotations

import argparse
import json
import sys
import warnings
from pathlib import Path

import numpy as np
import pandas as pd
from mcap.reader import make_reader

from analysis.cli import Parser, UsageError, one_line_errors, positive
from analysis.metrics import final as finals
from analysis.tables.check import SEED_MAX, SEED_MIN
from analysis.tables.load import find_logs, load_run
from pbrl.log.reader import LogError, LogScan, iter_log, read_metadata, summary_problems, trailing

COLUMNS = [
    "path",
    "task",
    "condition",
    "seed",
    "status",
    "generations",
    "training_episodes",
    "preferences",
    "final",
    "wall_s",
    "reason",
]


def _lock_holder(folder: Path):
    """The job lock's holder, where pbrl has a job lock (issue 11); None otherwise or when unlocked."""
    try:
        from pbrl.job.lock import lock_holder  # not pbrl.job.directory, which imports torch
    except ImportError:
        return None
    try:
        return lock_holder(folder)
    except OSError:
        return None


def _from_summary(path: Path, last_n: int) -> dict | None:
    """The row of a log with a summary section; None when it has none (truncated / being written)."""
    from mcap_protobuf.decoder import DecoderFactory

    problem = summary_problems(path)
    if problem:
        raise LogError(f"{path}: {'damaged' if problem.startswith(trailing(0)[:-7]) else 'altered log'} ({problem})")
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        try:
            summary = reader.get_summary()
        except Exception:
            return None
        if summary is None or summary.statistics is None:
            return None
        meta = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
        topics = {c.id: c.topic for c in summary.channels.values()}
        counts = {topics[i]: n for i, n in summary.statistics.channel_message_counts.items() if i in topics}
        tail = []
        if counts.get("/generation"):
            for _, _, _, msg in reader.iter_decoded_messages(topics=["/generation"], reverse=True):
                tail.append(msg.mean_best8)
                if len(tail) == last_n:
                    break
    stats = summary.statistics
    return {
        "meta": meta,
        "counts": counts,
        "tail": tail,
        "wall_s": (stats.message_end_time - stats.message_start_time) / 1e9 if stats.message_count else float("nan"),
    }


def _from_stream(path: Path, last_n: int, verify: bool = False) -> dict:
    """The row of any log, streamed; verify: also every episode's stored true_return against its rewards."""
    scan = LogScan(path)
    tail, first_time, last_time = [], None, None
    for _, msg, log_time in iter_log(path, topics={"/generation"}, scan=scan):
        tail = [*tail[-(last_n - 1) :], msg.mean_best8] if last_n > 1 else [msg.mean_best8]
        first_time = log_time if first_time is None else first_time
        last_time = log_time
    if scan.damaged:  # the CRC-validating reader found damaged chunks
        raise LogError(f"{path}: altered ({scan.damage})" if scan.altered else f"{path}: {scan.damage}")
    if verify:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            load_run(path, tables=("episodes",))  # LogError for an altered log
    wall = (last_time - first_time) / 1e9 if first_time is not None else float("nan")
    return {"meta": scan.metadata, "counts": scan.counts, "tail": tail[::-1], "wall_s": wall, "complete": scan.complete}


def run_row(
    path: Path, root: Path | None = None, verify: bool = False, final_generations: int = finals.GENERATIONS
) -> dict:
    """One run's row (COLUMNS). verify: read the whole file, checking every chunk's CRC and every
    episode's stored true_return."""
    path = Path(path)
    shown = str(path.relative_to(root)) if root is not None and path.is_relative_to(root) else str(path)
    row = dict.fromkeys(COLUMNS, None)
    row.update(
        path=shown,
        generations=0,
        training_episodes=0,
        preferences=0,
        final=float("nan"),
        wall_s=float("nan"),
        reason="",
    )
    try:
        meta = read_metadata(path)
        cfg = json.loads(meta["config"])
        seed = int(meta.get("seed", -1))
        row.update(task=meta.get("task"), condition=meta.get("condition"))
        if not SEED_MIN <= seed <= SEED_MAX:
            raise LogError(f"{path}: seed {seed} is outside int64, which is what analysis holds seeds as")
        row.update(seed=seed)
        info = None if verify else _from_summary(path, final_generations)
        if info is None:
            info = _from_stream(path, final_generations, verify)
    except (LogError, OSError, ValueError, KeyError) as err:
        row.update(status="damaged", reason=str(err).replace(f"{path}: ", "", 1))
        return row
    end = info["meta"].get("pbrl_end")
    holder = _lock_holder(path.parent)
    if holder is not None and end is None:
        status = "running"
    elif end is not None and info.get("complete", True):
        status = end.get("status", "truncated")
    else:
        status = "truncated"
    gens = info["counts"].get("/generation", 0)
    row.update(
        status=status,
        generations=gens,
        training_episodes=gens * (cfg["task"]["children"] + cfg["task"]["population"]),
        preferences=info["counts"].get("/preference", 0) + info["counts"].get("/ranking", 0),  # a ranking is a query
        final=float(np.mean(info["tail"])) if info["tail"] else float("nan"),
        wall_s=info["wall_s"],
    )
    return row


def list_runs(path: Path, verify: bool = False, final_generations: int = finals.GENERATIONS) -> pd.DataFrame:
    """COLUMNS for every log.mcap under `path` (or the one file), sorted by path."""
    path = Path(path)
    root = path if path.is_dir() else None
    rows = [run_row(p, root, verify, final_generations) for p in find_logs(path)]
    frame = pd.DataFrame(rows, columns=COLUMNS)
    return frame.astype({"seed": "Int64", "generations": "int64", "training_episodes": "int64", "preferences": "int64"})


def parser() -> argparse.ArgumentParser:
    p = Parser(
        prog="python -m analysis.runs",
        description="List the pbrl runs under a folder, one line each, from the logs' summaries and metadata (no episode is decoded).",
    )
    p.add_argument("path", type=Path, help="a folder searched recursively for log.mcap files, or one log")
    out = p.add_mutually_exclusive_group()
    out.add_argument("--csv", action="store_true", help="CSV on stdout instead of a table")
    out.add_argument("--json", action="store_true", help="JSON lines on stdout (one object per run)")
    p.add_argument(
        "--verify",
        action="store_true",
        help="read every record: check every chunk's CRC and every episode's stored true_return, so a damaged "
        "or re-summed complete log shows as damaged (reads whole files)",
    )
    finals.add_argument(p, positive)
    return p


@one_line_errors
def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    if args.path.is_file():
        read_metadata(args.path)  # a file that is not a pbrl log at all: one line (a damaged log is a row)
    frame = list_runs(args.path, args.verify, args.final_generations)
    if frame.empty:
        raise UsageError(f"{args.path}: no log.mcap in it or under it")
    if args.csv:
        frame.to_csv(sys.stdout, index=False)
    elif args.json:
        frame.to_json(sys.stdout, orient="records", lines=True)
    else:
        shown = frame.copy()
        shown["final"] = shown["final"].map(lambda v: f"{v:.4g}")
        shown["wall_s"] = shown["wall_s"].map(lambda v: f"{v:.1f}")
        if not shown["reason"].astype(bool).any():
            shown = shown.drop(columns="reason")
        print(shown.to_string(index=False))
    return 0
