"""`python -m analysis.runs DIR`: one line per run found under DIR, without decoding any episode.

Columns (`COLUMNS`): path, task, condition, seed, status, generations, training_episodes,
preferences, mean_best8 (the last generation's mean-of-best-8), wall_s (first to last record).

status:
    running      a live process holds the job directory's lock (`pbrl.jobdir.lock_holder`, where it exists)
    complete, interrupted, failed
                 the `pbrl_end` record the run wrote when it closed its log
    truncated    no end record and no live lock: a killed run (or, without the job lock, one still running)
    damaged      not readable as a pbrl log (bad magic, no metadata, a log without a summary whose
                 chunks fail their CRC; with --verify, any log whose chunks fail their CRC)

A complete log is read from its summary section (counts per topic, first and last record times,
the metadata records) plus its last `/generation` message: milliseconds, whatever its size. A log
without a summary (truncated, or still being written) is streamed once, decoding only its
`/generation` messages.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import pandas as pd
from mcap.reader import make_reader

from analysis.load import find_logs
from pbrl.log.reader import LogError, LogScan, iter_log, read_metadata

COLUMNS = ["path", "task", "condition", "seed", "status", "generations", "training_episodes", "preferences", "mean_best8", "wall_s"]


def _lock_holder(folder: Path):
    """The job lock's holder, where pbrl has a job lock (issue 11); None otherwise or when unlocked."""
    try:
        from pbrl.joblock import lock_holder  # not pbrl.jobdir, which imports torch
    except ImportError:
        return None
    try:
        return lock_holder(folder)
    except OSError:
        return None


def _from_summary(path: Path) -> dict | None:
    """The row of a log with a summary section; None when it has none (truncated / being written)."""
    from mcap_protobuf.decoder import DecoderFactory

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
        last = None
        if counts.get("/generation"):
            for _, _, _, msg in reader.iter_decoded_messages(topics=["/generation"], reverse=True):
                last = msg
                break
    stats = summary.statistics
    return {
        "meta": meta,
        "counts": counts,
        "last": last,
        "wall_s": (stats.message_end_time - stats.message_start_time) / 1e9 if stats.message_count else float("nan"),
    }


def _from_stream(path: Path) -> dict:
    scan = LogScan(path)
    last, first_time, last_time = None, None, None
    for _, msg, log_time in iter_log(path, topics={"/generation"}, scan=scan):
        last = msg
        first_time = log_time if first_time is None else first_time
        last_time = log_time
    if getattr(scan, "damaged", False):  # the CRC-validating reader found damaged chunks
        raise LogError(f"{path}: damaged ({scan.damage})")
    wall = (last_time - first_time) / 1e9 if first_time is not None else float("nan")
    return {"meta": scan.metadata, "counts": scan.counts, "last": last, "wall_s": wall, "complete": scan.complete}


def run_row(path: Path, root: Path | None = None, verify: bool = False) -> dict:
    """One run's row (COLUMNS). verify: also check every chunk's CRC (reads the whole file, decodes nothing)."""
    path = Path(path)
    shown = str(path.relative_to(root)) if root is not None and path.is_relative_to(root) else str(path)
    row = dict.fromkeys(COLUMNS, None)
    row.update(path=shown, generations=0, training_episodes=0, preferences=0, mean_best8=float("nan"), wall_s=float("nan"))
    try:
        meta = read_metadata(path)
        cfg = json.loads(meta["config"])
        row.update(task=meta.get("task"), condition=meta.get("condition"), seed=int(meta.get("seed", -1)))
        info = None if verify else _from_summary(path)
        if info is None:
            info = _from_stream(path)
    except (LogError, OSError, ValueError, KeyError) as err:
        row.update(status="damaged", reason=str(err))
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
        preferences=info["counts"].get("/preference", 0),
        mean_best8=float(info["last"].mean_best8) if info["last"] is not None else float("nan"),
        wall_s=info["wall_s"],
    )
    return row


def list_runs(path: Path, verify: bool = False) -> pd.DataFrame:
    """COLUMNS for every log.mcap under `path` (or the one file), sorted by path."""
    path = Path(path)
    root = path if path.is_dir() else None
    rows = [run_row(p, root, verify) for p in find_logs(path)]
    frame = pd.DataFrame(rows, columns=COLUMNS)
    return frame.astype({"seed": "Int64", "generations": "int64", "training_episodes": "int64", "preferences": "int64"})


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="python -m analysis.runs",
        description="List the pbrl runs under a folder, one line each, from the logs' summaries and metadata (no episode is decoded).",
    )
    p.add_argument("path", type=Path, help="a folder searched recursively for log.mcap files, or one log")
    out = p.add_mutually_exclusive_group()
    out.add_argument("--csv", action="store_true", help="CSV on stdout instead of a table")
    out.add_argument("--json", action="store_true", help="JSON lines on stdout (one object per run)")
    p.add_argument("--verify", action="store_true",
                   help="read every chunk and check its CRC, so a damaged complete log shows as damaged (reads whole files)")  # fmt: skip
    return p


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    try:
        frame = list_runs(args.path, args.verify)
    except FileNotFoundError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    if frame.empty:
        print(f"no log.mcap under {args.path}", file=sys.stderr)
        return 1
    if args.csv:
        frame.to_csv(sys.stdout, index=False)
    elif args.json:
        frame.to_json(sys.stdout, orient="records", lines=True)
    else:
        shown = frame.copy()
        shown["mean_best8"] = shown["mean_best8"].map(lambda v: f"{v:.4g}")
        shown["wall_s"] = shown["wall_s"].map(lambda v: f"{v:.1f}")
        print(shown.to_string(index=False))
    return 0


if __name__ == "__main__":
    sys.exit(main())
