"""report.md: the text around the report's tables and figures."""

from __future__ import annotations

import pandas as pd

from analysis.figures import panels
from analysis.metrics import bootstrap, inventory
from analysis.metrics import final as finals
from analysis.report import markdown
from analysis.report.heldout import smoothing_note
from analysis.report.results import Results
from analysis.report.table1 import table1_markdown
from analysis.tables.dataset import Dataset


def report_markdown(ds: Dataset, res: Results, formats: tuple[str, ...], window: int, extra: list[str] = ()) -> str:
    """report.md: the opening and the claims, the paper's figures and Table 1, the sections of
    `extra` (held-out diagnostics, settings, shapes, human labels), the runs, seeds and bad logs."""
    image = "png" if "png" in formats else formats[0]
    lines = [
        *_opening(ds, res),
        *_paper_figures(res, image, window),
        *extra,  # sections of other modules (analysis.report.heldout, settings, shapes, human)
        *_runs_and_seeds(res),
        *_problems(ds, res),
    ]
    if lines[-1] == "":
        lines.append("None.")
    return "\n".join(lines) + "\n"


def _opening(ds: Dataset, res: Results) -> list[str]:
    """The title, what was loaded, what the runs achieved, and the paper's claims (or why not)."""
    tasks = ", ".join(markdown.escape(panels.task_title(t)) for t in sorted(ds.identity["task"].unique())) or "none"
    definition = finals.describe(res.final_generations)
    if res.claims is not None:
        claims = [
            f"Each claim of sections 3.1, 4.4, 5.1-5.4, footnotes 14-15 and Table 1 with the paper's number or ordering and ours. "
            f'"Final": {definition}, then mean ± sd over its condition\'s seeds. n: runs per side; effect: the quantity '
            "the claim is about, signed so that the claim says it is positive (the note names it); ci_low, ci_high: its 95 % "
            f"percentile bootstrap interval over seeds ({bootstrap.RESAMPLES:,} resamples, fixed seed); p: exact rank-sum "
            "between conditions, exact signed-rank for a level or for the paired early-late change of the same runs. "
            "verdict: yes = significant at 0.05 the claimed way (for a claimed equality: the whole interval within the "
            "margin the note gives); holds on means = the means point that way, not significantly; not decided = they "
            "point the other way, not significantly; no = significantly the other way. Data: `claims.csv`.",
            "",
            markdown.table(res.claims),
        ]
    else:
        claims = [
            "Not shown: the claims compare both tasks' four conditions (copy_memory and pendulum_xy; true_return, return_model, "
            "reward_model, no_memory), each one setting run over seeds. Missing here: "
            + "; ".join(markdown.escape(m) for m in res.claims_missing)
            + "."
        ]
    return [
        "# pbrl analysis report",
        "",
        f"Logs under {markdown.code(ds.root)}: {len(ds.runs) + len(ds.bad)} found, {len(ds.runs)} runs loaded "
        f"({len(ds.truncated)} truncated or damaged, read up to their last complete chunk), {len(ds.bad)} unreadable or altered and left out. "
        f"Tasks: {tasks}. Every number is recomputed from the logs' raw records; runs are pooled only over seeds "
        "(every other setting that differs between runs makes its own group, named by the keys that differ).",
        "",
        "## What the runs achieved",
        "",
        f"Per task and group: {definition}; final_mean and final_sd over its seeds (sd needs two); preferences: asked per run "
        "(mean); accuracy: the model's fresh predictions over all of a run's queries (mean over runs); wall_s: seconds from a "
        "run's first to its last record (mean). Data: `achieved.csv`, per run `runs.csv`.",
        "",
        markdown.table(res.achieved),
        "",
        "## The paper's claims beside ours",
        "",
        *claims,
        "",
    ]


def _rate_table(s: pd.DataFrame) -> pd.DataFrame:
    """Per task and group: preferences and episodes pooled over its runs, and the runs' own rates."""
    rate = (
        s[s["preferences"] > 0]
        .groupby(["task", "group"])
        .agg(
            runs=("run", "size"),
            preferences=("preferences", "sum"),
            episodes=("episodes", "sum"),
            rate_mean=("preference_rate", "mean"),
            rate_min=("preference_rate", "min"),
            rate_max=("preference_rate", "max"),
        )
        .reset_index()
    )
    rate.insert(5, "episodes_per_preference", rate["episodes"] / rate["preferences"])
    return rate


def _paper_figures(res: Results, image: str, window: int) -> list[str]:
    """Figures 2-4, the preference rate and Table 1, with their captions."""
    smoothed = smoothing_note(res.smooth)
    rate = _rate_table(res.summary)
    fig4 = res.figure4.drop(columns="condition").rename(
        columns={
            "mean": "mean of runs",
            "median": "median of runs",
            "q25": "runs q25",
            "q75": "runs q75",
            "pooled_mean": "mean over records",
            "runs": "seeds",
        }
    )
    return [
        "## Figure 2: return over training",
        "",
        f"![Figure 2](figure2.{image})",
        "",
        "Mean-of-best-8 return (mean true return of the eval episodes of the 8 best policies of each generation) "
        "against training episodes so far. Thick lines: median over the seeds of a group; thin lines: their mean (the paper "
        "draws means; one stuck run pulls a mean of 8 out of its own interquartile band, a median stays inside it); "
        "shaded: interquartile range between seeds. Colour: kernel size K of the model (7 return model, 1 reward model, "
        "N/A true return; a condition's further groups take other colours); dashed, in its own dark grey: the policy "
        "without memory. Copy Memory is shown from -2 to 0, the band where the conditions differ; where a line runs "
        "below -2 it is clipped and marked by ▼ at the lower edge (all values: `figure2.csv`). Runs are aligned on the "
        f"training-episodes axis (linear interpolation; a run counts only up to its last episode).{smoothed} Data: `figure2.csv`.",
        "",
        "## Figure 3: calibration",
        "",
        f"![Figure 3](figure3.{image})",
        "",
        "Confidence max(p, 1 - p) of each prediction (the model's probability at the moment of asking) against "
        "the fraction of correct predictions, in equal-count bins accumulated over all runs of a group; "
        "ties are left out, p = 0.5 counts half. Data: `figure3.csv`.",
        "",
        "## Figure 4: error rate and training loss",
        "",
        f"![Figure 4](figure4.{image})",
        "",
        "Bars: mean over all records of a group (every query for the error rate, every model round for the "
        "loss); narrow bars: interquartile range of the seeds' own means. Data: `figure4.csv`.",
        "",
        markdown.table(fig4),
        "",
        "## Preference rate",
        "",
        f"![Preference rate](preference_rate.{image})",
        "",
        f"Training episodes per preference over the last {window} generations (figure; `preference_rate.csv`) and "
        f"over whole runs (table: pooled over the runs of a group, and the mean, min and max of the runs' own rates).{smoothed}",
        "",
        markdown.table(rate),
        "",
        "## Table 1: hyperparameters",
        "",
        "Read from the logs' metadata (`config`, `policy_params`, `model_params`, `receptive_field*`); "
        '"x (y)": return model (reward model); values joined by " / " where a task\'s logs disagree. Data: `table1.csv`.',
        "",
        table1_markdown(res.table1, panels.task_title) if len(res.table1.columns) else "_(no runs)_",
        "",
    ]


def _runs_and_seeds(res: Results) -> list[str]:
    """The runs table (the columns that fit a page) and the seeds table."""
    definition = finals.describe(res.final_generations)
    runs_cols = [
        "run",
        "task",
        "group",
        "seed",
        "status",
        "generations",
        "episodes",
        "preferences",
        finals.column(res.final_generations),
        "error_rate",
        "loss",
        "preference_rate",
        "wall_s",
    ]
    return [
        "## Runs",
        "",
        markdown.table(res.runs[[c for c in runs_cols if c in res.runs.columns]]) if len(res.runs) else "_(none)_",
        "",
        f"{finals.column(res.final_generations)}: {definition}. All columns, with paths: `runs.csv`; per generation: `generations.csv`.",
        "",
        "## Seeds",
        "",
        markdown.table(res.seeds),
        "",
    ]


def _problems(ds: Dataset, res: Results) -> list[str]:
    """One line per missing seed, bad, truncated, damaged or unanalysed log, and run that did not complete."""
    lines = ["## Missing or bad logs", ""]
    where = lambda path: markdown.code(inventory.relative(path, ds.root))
    missing = res.seeds[res.seeds["missing_seeds"] != ""]
    for row in missing.itertuples():
        lines.append(
            f"- missing: {markdown.escape(row.task)} / {markdown.escape(row.group)}: seeds {markdown.escape(row.missing_seeds)} missing"
        )
    for b in ds.bad:
        lines.append(f"- bad (left out): {where(b.path)}: {markdown.escape(b.reason.replace(str(b.path) + ': ', ''))}")
    for r in ds.truncated:
        lines.append(
            f"- {'damaged' if r.damaged else 'truncated'} (read in part): {where(r.path)}: {r.records} records recovered ({markdown.escape(r.error)})"
        )
    for other in ds.others:
        lines.append(f"- not analysed (not named log.mcap): {where(other)}")
    for r in ds.runs:
        if r.complete and r.status != "complete":
            lines.append(
                f"- ended {markdown.escape(r.status)}: {where(r.path)}: "
                + "; ".join(markdown.escape(f"{k}={v}") for k, v in r.end.items() if k != "status")
            )
    return lines
