"""`python -m analysis.label LOG_OR_DIR -o labels.mcap [--pairs queries|random] [--n N]`: label
pairs of saved logs by hand, on the labelling page of `teacher=human` (docs/labelling.md).

--pairs queries (default): exactly the pairs the runs asked their teacher (every /preference
record), all of them or a uniform sample of --n; random: --n pairs of two distinct training
episodes of one generation, the run and generation drawn uniformly. The order is shuffled (--seed).
Each answer goes to the labels file the moment it arrives (pbrl/feedback/human/labels.py), with the source
log's episode indices, the oracle's label and the source model's P(first); `analysis.report` shows
human-oracle and human-model agreement from it. An existing labels file is an error, never
overwritten; Ctrl-C or SIGTERM closes the file with what was answered (status `interrupted`).
"""

from __future__ import annotations

import argparse
import math
import signal
import sys
import threading
from pathlib import Path

import numpy as np
import pandas as pd
import yaml

from analysis.cli import Parser, UsageError, add_cache_arguments, cache_of, one_line_errors, ranged
from analysis.tables.load import find_logs, load_run, warning_lines
from pbrl.log.reader import LogError

CONF_TASKS = Path(__file__).resolve().parents[1] / "conf" / "task"
DEFAULT_RANDOM = 50


class LabelError(ValueError):
    """Bad input to analysis.label; the message names the file or option."""


def question(config: dict, task: str) -> str:
    """The task's question: the run's config (task.question), else conf/task/<task>.yaml."""
    q = config.get("task", {}).get("question")
    if q:
        return q
    path = CONF_TASKS / f"{task}.yaml"
    if path.is_file():
        q = (yaml.safe_load(path.read_text()) or {}).get("question")
    return q or "Which episode is better?"


def oracle(return_a: float, return_b: float) -> str:
    return "first" if return_a > return_b else "second" if return_a < return_b else "tie"


def choose_pairs(runs: list, mode: str, n: int | None, rng: np.random.Generator) -> pd.DataFrame:
    """One row per pair to label: run index, generation, episode_a, episode_b, preference, run_label, prob_first."""
    rows = []
    if mode == "queries":
        for k, run in enumerate(runs):
            p = run.tables["preferences"]
            for r in p.itertuples(index=False):
                rows.append(
                    (
                        k,
                        int(r.generation),
                        int(r.episode_a),
                        int(r.episode_b),
                        int(r.preference),
                        str(r.label),
                        float(r.prob_first),
                    )
                )
        if not rows:
            raise LabelError("no /preference records in the logs given (a true-return condition?); use --pairs random")
        pick = rng.permutation(len(rows))[: n if n is not None else len(rows)]
        rows = [rows[i] for i in pick]
    else:
        train = [run.tables["episodes"].query("role != 'eval'") for run in runs]
        groups = [
            (k, g, frame)
            for k, t in enumerate(train)
            for g, frame in t.groupby("generation", observed=True)
            if len(frame) >= 2
        ]
        if not groups:
            raise LabelError("no generation with two training episodes in the logs given")
        for _ in range(n if n is not None else DEFAULT_RANDOM):
            k, g, frame = groups[int(rng.integers(len(groups)))]
            i, j = rng.choice(len(frame), 2, replace=False)
            a, b = frame.iloc[i], frame.iloc[j]
            p = (
                1.0 / (1.0 + math.exp(b.predicted_return - a.predicted_return))
                if math.isfinite(a.predicted_return) and math.isfinite(b.predicted_return)
                else math.nan
            )
            rows.append((k, int(g), int(a.episode), int(b.episode), -1, "", p))
    return pd.DataFrame(
        rows, columns=["run", "generation", "episode_a", "episode_b", "preference", "run_label", "prob_first"]
    )


def announce(line: str) -> None:
    print(line, file=sys.stderr, flush=True)


MAX_PAIRS = 100_000  # one person's session; the pairs and their episodes are held in memory


def parser() -> argparse.ArgumentParser:
    p = Parser(
        prog="python -m analysis.label",
        description=__doc__.split("\n\n")[0],
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("source", type=Path, help="a log.mcap, or a folder searched recursively for log.mcap files")
    p.add_argument("-o", "--output", type=Path, required=True, help="the labels file to write (must not exist)")
    p.add_argument(
        "--pairs",
        choices=("queries", "random"),
        default="queries",
        help="the runs' own queries (default) or random pairs of one generation's training episodes",
    )
    p.add_argument(
        "--n",
        type=ranged(1, MAX_PAIRS),
        default=None,
        help=f"how many pairs, at most {MAX_PAIRS} (default: every query; {DEFAULT_RANDOM} random pairs)",
    )
    p.add_argument("--seed", type=ranged(0, 2**63 - 1), default=0, help="for the sample and the order of the pairs")
    p.add_argument("--host", default="127.0.0.1")
    p.add_argument("--port", type=ranged(0, 65535), default=0, help="0: any free port")
    p.add_argument("--labeler", default="", help="the name recorded when the page gives none")
    add_cache_arguments(p)
    return p


@one_line_errors
def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    try:
        import pbrl.feedback.human.server  # noqa: F401  (the `human` extra: starlette, uvicorn)
    except ImportError as err:
        raise UsageError(f"analysis.label needs the human extra (pip install 'pbrl[human]'): {err}") from None
    try:
        return label(args)
    except LabelError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2


def _checked_input(args) -> list[Path]:
    """The logs to label from; LabelError for an -o that exists or has no folder, a bad --n, no logs."""
    out: Path = args.output
    if out.exists():
        raise LabelError(f"{out} exists; a labels file is never overwritten (choose another -o)")
    if not out.parent.is_dir():
        raise LabelError(f"{out.parent}: no such folder for -o")
    if args.n is not None and args.n < 1:
        raise LabelError(f"--n {args.n}: must be >= 1")
    try:
        logs = find_logs(args.source)
    except FileNotFoundError as err:
        raise LabelError(str(err)) from err
    if not logs:
        raise LabelError(f"{args.source}: no log.mcap under it")
    return logs


def _pairs_to_ask(args, logs: list[Path]) -> tuple[list, pd.DataFrame, dict]:
    """The runs (scalar tables), the pairs chosen from them, and the chosen episodes with their arrays
    ((run index, episode) -> row with observations, actions, true_return)."""
    root = args.source if args.source.is_dir() else None
    cache = cache_of(args)  # the scalar tables; the chosen episodes' arrays always come from the log
    with warning_lines():
        try:
            runs = [load_run(p, root, tables=("episodes", "preferences"), cache=cache) for p in logs]
        except LogError as err:
            raise LabelError(str(err)) from err
        pairs = choose_pairs(runs, args.pairs, args.n, np.random.default_rng(args.seed))
        episodes = {}  # (run, episode) -> observations, actions, true_return
        for k, chosen in pairs.groupby("run"):
            gens = set(chosen["generation"].tolist())
            full = load_run(
                logs[k],
                root,
                arrays=True,
                want_arrays=lambda g, role, gens=gens: g in gens and role != "eval",
                tables=("episodes",),
                cache=cache,
            )
            e = full.tables["episodes"]
            wanted = set(chosen["episode_a"]) | set(chosen["episode_b"])
            for r in e[e["episode"].isin(wanted)].itertuples(index=False):
                episodes[(k, int(r.episode))] = r
    return runs, pairs, episodes


def label(args) -> int:
    out: Path = args.output
    logs = _checked_input(args)
    runs, pairs, episodes = _pairs_to_ask(args, logs)

    from pbrl.feedback.human.labels import LabelsFile
    from pbrl.feedback.human.server import BindError, LabelServer
    from pbrl.feedback.human.session import Session
    from pbrl.feedback.human.teacher import episode_payload

    session = Session(question(runs[0].config, runs[0].metadata["task"]), runs[0].metadata["task"], args.labeler)
    session.confirm_s = 30.0  # the page's 200 waits for recorded(): the answer is in the labels file
    try:
        server = LabelServer(session, args.host, args.port, host_key="--host", port_key="--port")
    except BindError as err:
        raise LabelError(str(err)) from err
    meta = {"sources": [str(p) for p in logs], "pairs": args.pairs, "n": len(pairs), "seed": args.seed}
    stop = threading.Event()
    main_thread = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGTERM, lambda *_: stop.set()) if main_thread else None
    labels = LabelsFile(out, meta)
    announce(f"labelling page: {server.url}")
    announce(f"{len(pairs)} pairs from {len(logs)} log(s) -> {out}")
    status, code = "complete", 0
    try:
        for i, p in enumerate(pairs.itertuples(index=False)):
            run = runs[p.run]
            a, b = episodes[(p.run, p.episode_a)], episodes[(p.run, p.episode_b)]
            task = run.metadata["task"]
            payload = {
                "task": task,
                "question": question(run.config, task),
                "generation": p.generation,
                "preference": p.preference,
                "a": episode_payload(p.episode_a, a.observations, a.actions),
                "b": episode_payload(p.episode_b, b.observations, b.actions),
            }
            qid = session.post(payload, progress={"generation": p.generation, "pair": i, "pairs": len(pairs)})
            reply = session.wait(qid, None, stop.is_set)
            if reply is None:
                status, code = "interrupted", 143
                break
            labels.add(
                source_log=str(logs[p.run]),
                run=run.run,
                task=task,
                condition=run.metadata["condition"],
                seed=int(run.metadata["seed"]),
                pairs=args.pairs,
                preference=p.preference,
                generation=p.generation,
                episode_a=p.episode_a,
                episode_b=p.episode_b,
                label=reply.label,
                oracle_label=oracle(a.true_return, b.true_return),
                run_label=p.run_label,
                prob_first=p.prob_first,
                return_a=float(a.true_return),
                return_b=float(b.true_return),
                response_s=reply.response_s,
                labeler=reply.labeler,
            )
            session.recorded(qid)
    except KeyboardInterrupt:
        status, code = "interrupted", 130
    finally:
        labels.close(status)
        session.finish("All pairs are labelled. Thank you!" if status == "complete" else "Labelling stopped.")
        server.close()
        if main_thread:
            signal.signal(signal.SIGTERM, previous)
    print(f"{labels.count} labels -> {out} ({status})", file=sys.stderr)
    return code
