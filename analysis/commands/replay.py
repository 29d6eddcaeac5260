"""`python -m analysis.replay LOG_OR_RUNS_DIR -o OUT`: a Rerun recording (.rrd) per run.

Per run (recording id `<task>-<condition>-seed<seed>`, application id `pbrl`); the entities and the
blueprint are `pbrl.viz.viewer`'s, shared with the live view (`log.live=rerun`):
    metrics/mean_best8, metrics/loss, metrics/accuracy, metrics/preference_rate
        Scalars, one row per generation, recomputed from the raw records (`analysis.metrics.paper`,
        and for a ranking run `analysis.metrics.shapes.with_effort`: its queries are the rankings and
        its accuracy the model's on their implied pairs, as in the report's rankings section;
        preference_rate = training episodes per query over the last 50 generations, as in the
        report), on the timelines `generation`, `training_episodes` (Figure 2's x axis) and `episode` (the
        log's index of the generation's last episode)
    eval/gen<G>/ep<i>
        the eval episodes of each selected generation (i = 0 for the highest-ranked policy), one row
        per step on the timeline `step` (0..T-1), also stamped with `generation` and `episode`:
        Pendulum-xy: the pendulum, a line strip from the pivot (0, 0) to the bob, and the bob, from
            the logged [cos θ, sin θ]: drawn as gymnasium renders it, bob at (-sin θ, cos θ) with y
            up, i.e. (-sin θ, -cos θ) in Rerun's 2-D view whose y axis points down (θ = 0 upright
            shows upright); four pendulums per row, 2.5 apart;
        Copy Memory: the observation and action traces up to the step, as line strips (x = step,
            y = value, larger values higher), the episodes stacked 1.5 apart (ep0 on top)
        a generic gymnasium task (`task.env_id`, `pbrl.viz.viewer_gym`): observation, action and reward
            traces per step (a scalar plot each), and episode 0 as the env's own rgb_array frames,
            re-played from its reset seed and logged actions, when the env has a renderer
            (`--no-frames`: traces only)
    preferences
        TextLog, one entry per preference: the two episodes, the teacher's label, the returns it
        compared and the model's P(first) when asked (level WARN where the model was wrong); for a
        ranking run one entry per ranking: the k episodes, the order given (tied episodes joined by
        `=`), their returns and the share of its implied pairs the model had right when asked (WARN
        below one half)
A default blueprint lays out the metric plots (x axis over the whole run), one tab per selected
generation (the newest shown), and the preferences; labels show on hover only.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import os
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import rerun as rr
from tqdm.auto import tqdm

from analysis.cli import HelpFormatter, Parser, UsageError, one_line_errors, positive
from analysis.commands import selection
from analysis.metrics import paper as metrics
from analysis.metrics import shapes
from analysis.outputs import OutputFolder, partial_file
from analysis.tables.dataset import concat
from analysis.tables.load import LogError, Run, find_logs, load_run, message_count, warning_lines
from pbrl.log.reader import read_metadata
from pbrl.tasks.registry import BUILTIN
from pbrl.viz import viewer, viewer_gym
from pbrl.viz.viewer import APP_ID, SERIES, blueprint


def recording_id(run: Run) -> str:
    m = run.metadata
    return viewer.recording_id(m["task"], m["condition"], m["seed"])


def read_run(path: Path, root: Path | None, spec: str | None, count: int, progress: bool) -> tuple[Run, list[int]]:
    """Load a run, with the arrays of the eval episodes of the selected generations only.

    The selection is first made over the generations the config's budget promises, so that one pass
    suffices; a truncated log that lacks some of them is read once more with the selection redone.
    Raises LogError for an unreadable log, ValueError for a spec naming a generation the run lacks."""
    cfg = json.loads(read_metadata(path)["config"])
    promised = list(range(cfg["budget"]["episodes"] // (cfg["task"]["children"] + cfg["task"]["population"])))
    chosen = set(selection.select(spec, promised, count))
    run = _load(path, root, chosen, progress)
    actual = sorted(set(run.tables["episodes"]["generation"].tolist()))
    wanted = selection.select(spec, actual, count)
    if not set(wanted) <= chosen:
        run = _load(path, root, set(wanted), progress)
    return run, wanted


def _load(path: Path, root: Path | None, chosen: set[int], progress: bool) -> Run:
    total = message_count(path) if progress else None
    with tqdm(total=total, unit="msg", desc=f"reading {path}", disable=not progress, leave=False) as bar:
        return load_run(
            path, root, arrays=True, want_arrays=lambda g, role: role == "eval" and g in chosen, progress=bar.update
        )


def write_recording(
    run: Run, generations: list[int], out: Path, timeline: str = "generation", frames: bool = True
) -> Path:
    """One .rrd for one loaded run (episodes of `generations` with arrays); returns its path. The
    recording is built in memory and written in one go (a replay of `--generations all` of a long
    Pendulum-xy run needs its few hundred MB of memory).
    frames: for a generic gymnasium task, episode 0 of each drawn generation also as the env's own
    rgb_array frames (`pbrl.viz.viewer_gym.replay_frames`), where it has a renderer."""
    out.parent.mkdir(parents=True, exist_ok=True)
    os.environ.setdefault(
        "SDL_VIDEODRIVER", "dummy"
    )  # rgb_array frames need no display; SDL would complain of XDG_RUNTIME_DIR per env
    rec = rr.RecordingStream(APP_ID, recording_id=recording_id(run))
    task = run.metadata["task"]
    episodes = run.tables["episodes"]
    evals = episodes[(episodes["role"] == "eval") & episodes["generation"].isin(generations)]
    preferences, rankings = concat([run], "preferences"), concat([run], "rankings")
    gens = metrics.per_generation(concat([run], "episodes"), preferences, concat([run], "models"))
    if len(rankings):  # the queries, accuracy and rate of a ranking run are its rankings'
        rankings = shapes.fresh(rankings)
        gens = shapes.with_effort(gens, rankings, preferences)
    rate = metrics.preference_rate(gens, viewer.WINDOW)  # the report's "training episodes per preference"
    gens = (
        gens.merge(rate[["run", "generation", "rate_window"]], on=["run", "generation"], how="left")
        if len(rate)
        else gens.assign(rate_window=np.nan)
    )
    has = [e for e, (col, _, _) in SERIES.items() if gens[col].notna().any()]
    n_eval = int(evals.groupby("generation").size().max()) if len(evals) else 8
    steps = int(run.metadata.get("steps_per_episode") or (evals["steps"].max() if len(evals) else 1))
    last = int(gens["generation"].max()) if len(gens) else 0
    stream = (
        rec.binary_stream()
    )  # written by us at the end: rerun's own file sink hangs and leaves a partial file on a full disk
    rec.send_blueprint(
        blueprint(task, generations, has, timeline, steps, n_eval, last_generation=last),
        make_active=False,
        make_default=True,
    )
    rec.send_recording_name(f"{task} / {run.metadata['condition']} / seed {run.metadata['seed']}")
    rec.send_property(
        "run",
        rr.AnyValues(
            task=task,
            condition=run.metadata["condition"],
            seed=int(run.metadata["seed"]),
            path=str(run.path),
            status=run.status,
            generations=len(gens),
            drawn_generations=",".join(map(str, generations)),
        ),
    )
    _scalars(rec, gens, episodes)
    for g, group in evals.groupby("generation", sort=True):
        for slot, ep in enumerate(group.sort_values("episode").itertuples(index=False)):
            _episode(rec, task, int(g), slot, ep)
            if frames and slot == 0 and task not in BUILTIN:
                pictures = viewer_gym.replay_frames(
                    json.loads(run.metadata["config"]), ep.reset_seed, ep.observations, ep.actions
                )
                if pictures:
                    viewer_gym.send_frames(rec, viewer.episode_entity(int(g), 0), pictures, int(g), int(ep.episode))
    _preferences(rec, run.tables["preferences"])
    _rankings(rec, rankings)
    rec.flush()
    rec.disconnect()
    with open(out, "wb") as f:  # an OSError (a full disk) is raised here, with the path
        f.write(stream.read(flush=True) or b"")
    return out


def _scalars(rec: rr.RecordingStream, gens: pd.DataFrame, episodes: pd.DataFrame) -> None:
    last_episode = episodes.groupby("generation")["episode"].max()
    for entity, (col, _, _) in SERIES.items():
        rows = gens[gens[col].notna()]
        if rows.empty:
            continue
        viewer.series_styles(rec, [entity])
        viewer.send_scalars(
            rec,
            entity,
            rows["generation"].to_numpy(),
            rows["episodes"].to_numpy(),
            last_episode.reindex(rows["generation"]).to_numpy(),
            rows[col].to_numpy(dtype=np.float64),
        )


def _episode(rec: rr.RecordingStream, task: str, generation: int, slot: int, ep) -> None:
    """One eval episode (an episodes row with observations (T, obs_dim), actions (T, act_dim))."""
    viewer.send_episode(
        rec, task, generation, slot, ep.observations, ep.actions, int(ep.episode), float(ep.true_return), ep.rewards
    )


def _preferences(rec: rr.RecordingStream, prefs: pd.DataFrame) -> None:
    if prefs.empty:
        return
    out = metrics.outcomes(prefs)
    verdict = np.where(
        out["correct"].isna(),
        "tie",
        np.where(
            out["correct"] == 1.0, "model right", np.where(out["correct"] == 0.0, "model wrong", "model undecided")
        ),
    )
    text = [
        f"#{r.preference} gen {r.generation}: episode {r.episode_a} vs episode {r.episode_b} -> {r.label} "
        f"(returns {r.return_a:.4g} vs {r.return_b:.4g}; P(first) = {r.prob_first:.3f}, {v})"
        for r, v in zip(out.itertuples(index=False), verdict)
    ]
    level = np.where(verdict == "model wrong", "WARN", "INFO")
    rec.send_columns(
        "preferences",
        indexes=[
            rr.TimeColumn("generation", sequence=out["generation"].to_numpy()),
            rr.TimeColumn("episode", sequence=np.maximum(out["episode_a"], out["episode_b"]).to_numpy()),
        ],
        columns=rr.TextLog.columns(text=text, level=list(level)),
    )


def _ranking_text(r) -> str:
    """One ranking query as a line: `#q gen g: episodes [..] -> e1 > e2 = e3 (returns ..; ...)`."""
    if r.label == "skip":
        return f"#{r.preference} gen {r.generation}: episodes {list(r.episodes)} -> skipped"
    places: list[list[int]] = []
    for position, group in zip(r.order, r.groups):
        if group >= len(places):
            places.append([])
        places[group].append(int(r.episodes[position]))
    given = " > ".join(" = ".join(map(str, tied)) for tied in places)
    rest = len(r.episodes) - len(r.order)
    given += f" > the other {rest}" if rest else ""
    returns = ", ".join(f"{v:.4g}" for v in r.returns)
    scored = (
        f"model right on {r.accuracy:.0%} of its implied pairs" if not math.isnan(r.accuracy) else "no pair to score"
    )
    return f"#{r.preference} gen {r.generation}: episodes {list(r.episodes)} -> {given} (returns {returns}; {scored})"


def _rankings(rec: rr.RecordingStream, rankings: pd.DataFrame) -> None:
    """rankings: `analysis.metrics.shapes.fresh` output (its accuracy per ranking)."""
    if rankings.empty:
        return
    rows = list(rankings.itertuples(index=False))
    level = ["WARN" if r.label != "skip" and r.accuracy < 0.5 else "INFO" for r in rows]
    rec.send_columns(
        "preferences",
        indexes=[
            rr.TimeColumn("generation", sequence=rankings["generation"].to_numpy()),
            rr.TimeColumn("episode", sequence=np.array([max(r.episodes) for r in rows], dtype=np.int64)),
        ],
        columns=rr.TextLog.columns(text=[_ranking_text(r) for r in rows], level=level),
    )


def outputs(runs: list[Run], out: Path) -> list[Path]:
    """Where each run's .rrd goes: `out` itself for one run when it ends in .rrd, else
    `out/<recording id>.rrd`. Names never collide: where two runs share a name (also when it differs
    only in case, for case-insensitive file systems), each gets its run folder and a digest of the
    folder's exact path appended (`a/b/r` and `a_b/r` make the same safe name, not the same digest).
    ValueError for a name that would leave `out` (a real check, not an assert)."""
    if len(runs) == 1 and out.suffix == ".rrd":
        return [out]
    if out.suffix == ".rrd":
        raise ValueError(f"-o {out}: {len(runs)} runs need a folder for -o, not a .rrd file")
    names = [safe_file_name(recording_id(r)) for r in runs]
    folded = [n.casefold() for n in names]
    names = [
        f"{name}--{safe_file_name(run.run, 100)}-{hashlib.sha256(run.run.encode()).hexdigest()[:12]}"
        if folded.count(name.casefold()) > 1
        else name
        for run, name in zip(runs, names)
    ]
    seen: set[str] = set()
    paths = []
    for i, name in enumerate(names):
        while name.casefold() in seen:  # only if two digests collide as well
            name += f"-{i}"
        seen.add(name.casefold())
        path = out / f"{name}.rrd"
        if path.resolve().parent != out.resolve():  # names from logs never leave -o
            raise ValueError(f"{path}: a replay name made from a log would leave -o {out}")
        paths.append(path)
    return paths


def safe_file_name(text: str, limit: int = 150) -> str:
    """A log's strings (task, condition, run folder) as one file-name component: letters, digits and
    `.-_+=` kept, anything else (`/`, `..` at the start, control characters) replaced by `_`."""
    name = "".join(c if c.isascii() and (c.isalnum() or c in "._-+=") else "_" for c in str(text))
    while ".." in name:
        name = name.replace("..", ".")
    name = name.lstrip(".") or "_"
    return name[:limit]


def parser() -> argparse.ArgumentParser:
    p = Parser(
        prog="python -m analysis.replay",
        description=(
            "Write a Rerun recording (.rrd) of each pbrl run: the metrics per generation, the eval episodes of "
            "selected generations (Pendulum-xy: the pendulum moving over the steps; Copy Memory: observation and "
            "action traces), and the preferences as text. Open with `rerun FILE.rrd`; pick the `step` timeline to "
            "animate the episodes."
        ),
        epilog=(
            "Output: with one run and -o ending in .rrd, that file; otherwise -o is a folder (created) with one "
            "<task>-<condition>-seed<seed>.rrd per run (runs that would share a name get their run folder and a digest "
            "of it appended) and complete.json, written last. Files appear only once complete. GENERATIONS: "
            "comma-separated items: N (negative from the "
            "end), a:b:c (Python slice over the run's generations, e.g. ::50), first, last, all, auto (about "
            "--count evenly spaced, first and last included). Example: --generations 0,10,100,last. Size: the "
            "metrics and preferences of a 100k-episode run take a few MB; each drawn generation adds about 0.16 MB "
            "for Pendulum-xy (8 episodes x 200 steps) and 0.1 MB for Copy Memory, so the default stays small and "
            "`all` on a long Pendulum-xy run does not (3125 generations: about 500 MB)."
        ),
        formatter_class=HelpFormatter,
    )
    p.add_argument("path", type=Path, help="a log.mcap, or a folder searched recursively for log.mcap files")
    p.add_argument("-o", "--out", type=Path, required=True, help="FILE.rrd (one run) or a folder (any number of runs)")
    p.add_argument("--generations", default="auto", help="which generations' eval episodes to draw (see below)")
    p.add_argument("--count", type=positive, default=selection.DEFAULT_COUNT, help="generations drawn by `auto`")
    p.add_argument(
        "--timeline",
        default="generation",
        choices=["generation", "step", "episode", "training_episodes"],
        help="the timeline the viewer opens on",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    p.add_argument(
        "--no-frames",
        action="store_true",
        help="generic gymnasium tasks: traces only, no rgb_array frames of episode 0 re-played through the env",
    )
    return p


@one_line_errors
def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    progress = not args.no_progress and sys.stderr.isatty()  # bars redraw; into a file they only clutter it
    logs = find_logs(args.path)
    if not logs:
        raise UsageError(f"{args.path}: no log.mcap in it or under it")
    if args.out.suffix == ".rrd" and len(logs) > 1:
        raise UsageError(f"-o {args.out}: {len(logs)} logs need a folder for -o, not a .rrd file")
    root = args.path if args.path.is_dir() else None
    runs, picks, failed = [], [], []
    with warning_lines():
        for log in tqdm(logs, desc="runs", unit="run", disable=not progress or len(logs) == 1):
            try:
                run, generations = read_run(log, root, args.generations, args.count, progress)
            except LogError as err:
                if len(logs) == 1:
                    raise
                print(f"skipped: {err}", file=sys.stderr)
                failed.append(str(err))
                continue
            except ValueError as err:  # a bad --generations
                raise UsageError(f"{log}: {err}") from None
            runs.append(run)
            picks.append(generations)
    if not runs:
        raise UsageError(
            f"{args.path}: none of its {len(logs)} log.mcap files is a readable pbrl log (first: {failed[0]})"
        )
    try:
        paths = outputs(runs, args.out)
    except ValueError as err:
        raise UsageError(str(err)) from None
    if paths == [args.out]:
        with partial_file(args.out) as tmp:
            write_recording(runs[0], picks[0], tmp, args.timeline, frames=not args.no_frames)
    else:
        folder = OutputFolder(args.out, "analysis.replay")
        with folder as stage:
            for run, generations, path in zip(runs, picks, paths):
                write_recording(run, generations, stage / path.name, args.timeline, frames=not args.no_frames)
            folder.commit()
    for run, generations, path in zip(runs, picks, paths):
        print(f"{run.run}: {len(generations)} generations drawn -> {path} ({path.stat().st_size / 1e6:.1f} MB)")
    return 0
