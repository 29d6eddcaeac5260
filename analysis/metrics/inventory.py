"""What a folder holds, as tables: the runs loaded, the seeds each group has or lacks, and the logs
left out or read in part.

Paths in these tables are relative to the folder analysed (`relative`), so a committed CSV names no
machine's folders."""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from analysis.metrics.order import ordered, ordered_groups
from analysis.tables.dataset import BadLog
from analysis.tables.load import Run


def relative(path: Path, root: Path) -> str:
    """`path` relative to the analysed folder (its name for the folder itself, or a file analysed alone)."""
    path, root = Path(path), Path(root)
    base = root if root.is_dir() else root.parent
    try:
        return path.resolve().relative_to(base.resolve()).as_posix()
    except ValueError:
        return path.name


NO_ANSWERS = "no answered preferences"


def unanswered(runs: list[Run]) -> dict[str, str]:
    """{run: why its accuracy, error rate and calibration are not numbers} for the runs none of whose
    queries was answered with a preference (every answer a skip or a tie, or none asked)."""
    out = {}
    for r in runs:
        pairs = r.tables.get("preferences")
        rankings = r.tables.get("rankings")
        asked = (len(pairs) if pairs is not None else 0) + (len(rankings) if rankings is not None else 0)
        answered = (int(pairs["label"].isin(("first", "second")).sum()) if pairs is not None else 0) + (
            int((rankings["label"] == "ranked").sum()) if rankings is not None else 0
        )
        if not answered:
            out[r.run] = f"{NO_ANSWERS} ({asked} asked, all skips or ties)" if asked else f"{NO_ANSWERS} (none asked)"
    return out


def unanswered_lines(runs: list[Run], root: Path) -> list[str]:
    """The report's lines for `unanswered` runs (empty when every run has answers)."""
    found = unanswered(runs)
    if not found:
        return []
    lines = ["", "## Runs without answered preferences", ""]
    lines += [f"- `{run}`: {why}: accuracy, error rate and calibration: {NO_ANSWERS}" for run, why in found.items()]
    return [*lines, ""]


def runs_table(runs: list[Run], summary: pd.DataFrame, root: Path | None = None) -> pd.DataFrame:
    """One row per loaded run: identity, status, records, wall_s, the `metrics.run_summary` columns,
    path (relative to `root` when given)."""
    none = unanswered(runs)
    base = pd.DataFrame(
        [
            {
                **r.identity,
                "status": r.status,
                "records": r.records,
                "wall_s": r.wall_s,
                "note": "; ".join(
                    filter(
                        None,
                        [
                            r.error
                            if not r.complete
                            else "; ".join(f"{k}={v}" for k, v in r.end.items() if k != "status"),
                            none.get(r.run, ""),
                        ],
                    )
                ),
                "path": relative(r.path, root) if root is not None else str(r.path),
            }
            for r in runs
        ]
    )
    if base.empty:
        return base
    cols = [c for c in summary.columns if c not in base.columns or c == "run"]
    out = base.merge(summary[cols], on="run", how="left")
    front = ["run", "task", "condition", "group", "seed", "kernel_size", "history", "status", "records"]
    out = out[front + [c for c in out.columns if c not in front + ["note", "path"]] + ["note", "path"]]
    return out.sort_values(["task", "condition", "group", "seed", "run"], key=_condition_key, ignore_index=True)


def _condition_key(col: pd.Series) -> pd.Series:
    if col.name == "condition":
        order = {c: i for i, c in enumerate(ordered(col))}
        return col.map(order)
    return col


def seeds_table(runs: list[Run]) -> pd.DataFrame:
    """Per task and group: the seeds found, the seeds missing compared with the task's other groups,
    and seeds found twice. Only groups that have runs: a folder is not assumed to be any grid."""
    ident = pd.DataFrame([r.identity for r in runs], columns=["task", "condition", "group", "seed"])
    rows = []
    for task, t in ident.groupby("task", sort=True):
        all_seeds = sorted(set(t["seed"]))
        for group in ordered_groups(t):
            g = t[t["group"] == group]
            seeds = sorted(g["seed"])
            dupes = sorted({s for s in seeds if seeds.count(s) > 1})
            rows.append(
                {
                    "task": task,
                    "condition": g["condition"].iloc[0],
                    "group": group,
                    "runs": len(seeds),
                    "seeds": ", ".join(map(str, sorted(set(seeds)))),
                    "missing_seeds": ", ".join(str(s) for s in all_seeds if s not in seeds),
                    "duplicate_seeds": ", ".join(map(str, dupes)),
                }
            )
    return pd.DataFrame(
        rows, columns=["task", "condition", "group", "runs", "seeds", "missing_seeds", "duplicate_seeds"]
    )


def bad_table(bad: list[BadLog], truncated: list[Run], root: Path | None = None) -> pd.DataFrame:
    """The logs left out (bad: unreadable or altered) and those read only in part (truncated or damaged), each with the reason."""
    where = (lambda p: relative(p, root)) if root is not None else str
    rows = [
        {"path": where(b.path), "problem": "left out", "reason": b.reason.replace(str(b.path), where(b.path))}
        for b in bad
    ]
    rows += [
        {
            "path": where(r.path),
            "problem": f"{'damaged' if r.damaged else 'truncated'}, {r.records} records recovered",
            "reason": r.error,
        }
        for r in truncated
    ]
    return pd.DataFrame(rows, columns=["path", "problem", "reason"])
