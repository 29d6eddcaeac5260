"""The paper's claims beside ours: each row a claim of sections 5.1-5.4, footnotes 14-15 or Table 1,
with the paper's number or ordering, ours from the logs, and whether it holds.

`claims(episodes, summary, generations, calibration, table1)` -> one row per claim. A claim whose runs
are missing says so instead of guessing. "Final" is `analysis.metrics.final`'s (the mean-of-best-8 averaged
over each run's last 100 generations), then mean ± sd over the seeds of a condition.

`missing(identity)` says which runs the claims need that a folder lacks: both tasks with each of the
four conditions, each condition a single group of seeds (`analysis.tables.groups`); the report shows the
claims only when nothing is missing.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from analysis.metrics import final as finals

TASKS = ("copy_memory", "pendulum_xy")
CONDITIONS = ("true_return", "return_model", "reward_model", "no_memory")
COPY_MEMORY_STEPS = 7  # rewards per Copy Memory episode (R_1..R_7)
MEMORYLESS_BOUND = -1.25  # the best a memoryless Copy Memory policy can do: 0 on the random half, 1/2 on the zeros
REWARD_MODEL_OPTIMUM = -1.0  # footnote 15: always 1/2 in the second half
PAPER_TABLE1 = {  # (task, variant) -> (parameters, Table 1's receptive field)
    ("copy_memory", "return_model"): (441, 19),
    ("copy_memory", "reward_model"): (441, 1),
    ("pendulum_xy", "return_model"): (5497, 43),
    ("pendulum_xy", "reward_model"): (5761, 1),
}
COLUMNS = ["section", "claim", "paper", "pbrl", "holds", "note"]
# Likely reasons, shown where a claim does not hold (measured on the committed 8-seed grid, results/paper).
WHY_NOT = {
    "ordering": "see the rows below for which pair differs",
    "reward_vs_memoryless": "our Copy Memory reward-model runs end below the -1 optimum of footnote 15 (see there), level with the memoryless policy",
    "per_step": "the mean is pulled down by runs that got stuck (compare the median in runs.csv); the paper does not say whether -0.03 is per step or per episode",
    "local_optimum": "below -1: the GA with a reward model does not reach even that optimum in 100k episodes here; the paper gives no curve value to compare",
    "rate": "runs that get stuck keep asking: the early-stopping rule (ours; the paper gives none) asks more while the model is wrong",
    "calibration": "ours is the model's Bradley-Terry probability at the moment of asking, before it trains on that pair; the paper does not say how its confidences were taken",
}


def missing(identity: pd.DataFrame) -> list[str]:
    """What the claims need that the runs (one row per run: task, condition, group) lack; [] when nothing."""
    out = []
    for task in TASKS:
        for condition in CONDITIONS:
            groups = sorted(
                set(identity.loc[(identity["task"] == task) & (identity["condition"] == condition), "group"])
            )
            if not groups:
                out.append(f"{task} / {condition}: no runs")
            elif len(groups) > 1:
                out.append(f"{task} / {condition}: {len(groups)} settings ({'; '.join(groups)}), the claims need one")
    return out


def final_returns(generations: pd.DataFrame, last: int = finals.GENERATIONS) -> pd.DataFrame:
    """Per run: task, condition, seed, final (`analysis.metrics.final.per_run`)."""
    return finals.per_run(generations, last)


def gap_at(generations: pd.DataFrame, task: str, a: str, b: str, fraction: float, width: int = 100) -> float:
    """mean over seeds of condition a minus that of b, around `fraction` of the budget: over the
    `width` generations centred on the nearest generation."""
    g = generations[generations["task"] == task]
    if g.empty:
        return np.nan
    gen = int(round(fraction * (g["generation"].max())))
    window = g[(g["generation"] >= gen - width // 2) & (g["generation"] <= gen + width // 2)]
    means = window.groupby("condition", observed=True)["mean_best8"].mean()
    return float(means.get(a, np.nan) - means.get(b, np.nan))


def _fmt(mean: float, sd: float | None = None, digits: int = 3) -> str:
    if mean is None or np.isnan(mean):
        return "no runs"
    return f"{mean:.{digits}g}" if sd is None or np.isnan(sd) else f"{mean:.{digits}g} ± {sd:.{digits - 1}g}"


def _ordering(per_run: pd.DataFrame, task: str) -> tuple[str, list[str]]:
    t = per_run[per_run["task"] == task].groupby("condition", observed=True)["final"].agg(["mean", "std", "size"])
    order = list(t.sort_values("mean", ascending=False).index)
    text = " > ".join(f"{c} {_fmt(t.loc[c, 'mean'], t.loc[c, 'std'])} (n={int(t.loc[c, 'size'])})" for c in order)
    return text or "no runs", order


def claims(
    episodes: pd.DataFrame,
    summary: pd.DataFrame,
    generations: pd.DataFrame,
    calibration: pd.DataFrame,
    table1_rows: list[dict],
    final_generations: int = finals.GENERATIONS,
) -> pd.DataFrame:
    """The side-by-side table. table1_rows: dicts with task, variant, params, receptive_field_table1,
    receptive_field (one per task and trained model variant, from the logs' metadata)."""
    per_run = final_returns(generations, final_generations)
    c = _Claims(episodes, summary, generations, calibration, table1_rows, final_generations, per_run)
    for section in (_figure2_and_sections_5_1_to_5_3, _footnote14, _footnote15, _section5_4, _table1):
        section(c)
    return pd.DataFrame(c.rows, columns=COLUMNS)


@dataclass
class _Claims:
    """What the claims are checked against, and the rows found so far."""

    episodes: pd.DataFrame
    summary: pd.DataFrame
    generations: pd.DataFrame
    calibration: pd.DataFrame
    table1_rows: list[dict]
    last_n: int
    per_run: pd.DataFrame
    rows: list[dict] = field(default_factory=list)

    def __post_init__(self):
        self.stats = self.per_run.groupby(["task", "condition"], observed=True)["final"].agg(["mean", "std", "size"])

    def final(self, task: str, cond: str) -> tuple[float, float]:
        """Mean and sd over seeds of a condition's finals (NaN without runs)."""
        if (task, cond) not in self.stats.index:
            return np.nan, np.nan
        row = self.stats.loc[(task, cond)]
        return float(row["mean"]), float(row["std"])

    def add(self, section, claim, paper, ours, holds, note=""):
        self.rows.append(dict(section=section, claim=claim, paper=paper, pbrl=ours, holds=holds, note=note))


def _verdict(ok) -> str:
    return "n/a" if ok is None else ("yes" if ok else "no")


def _figure2_and_sections_5_1_to_5_3(c: _Claims) -> None:
    """Figure 2's orderings and the comparisons of sections 5.1-5.3."""
    final, add, verdict = c.final, c.add, _verdict
    per_run, generations = c.per_run, c.generations
    for task in ("copy_memory", "pendulum_xy"):
        text, order = _ordering(per_run, task)
        want = ["true_return", "return_model", "reward_model", "no_memory"]
        ok = None if len(order) < 4 else order == want
        add(
            "Fig. 2",
            f"{task}: final ordering of the conditions",
            " > ".join(want) + " (figure 2)",
            text,
            verdict(ok),
            "" if ok in (None, True) else WHY_NOT["ordering"],
        )

        tr, _ = final(task, "true_return")
        nm, _ = final(task, "no_memory")
        ok = None if np.isnan(tr) or np.isnan(nm) else tr > nm
        add(
            "5.1",
            f"{task}: memory matters (true return, H vs H = 1)",
            "memory drastically better",
            f"{_fmt(tr)} vs {_fmt(nm)}",
            verdict(ok),
        )

        rw, _ = final(task, "reward_model")
        ok = None if np.isnan(rw) or np.isnan(nm) else rw > nm
        add(
            "5.3",
            f"{task}: reward model with memory beats memoryless with true return",
            "reward model (memory) > no_memory (true return)",
            f"{_fmt(rw)} vs {_fmt(nm)}",
            verdict(ok),
            "" if ok in (None, True) else WHY_NOT["reward_vs_memoryless"],
        )

    rm, rm_sd = final("pendulum_xy", "return_model")
    tr, tr_sd = final("pendulum_xy", "true_return")
    ok = None if np.isnan(rm) or np.isnan(tr) else abs(tr - rm) <= max(tr_sd, rm_sd)
    add(
        "5.2",
        "pendulum_xy: return model almost equally good as the true return",
        "almost equal",
        f"return model {_fmt(rm, rm_sd)} vs true return {_fmt(tr, tr_sd)} (gap {_fmt(tr - rm)})",
        verdict(ok),
        "holds means the gap is within one seed-sd",
    )

    early = gap_at(generations, "copy_memory", "true_return", "return_model", 0.2)
    late = final("copy_memory", "true_return")[0] - final("copy_memory", "return_model")[0]
    ok = None if np.isnan(early) or np.isnan(late) else late < early
    add(
        "5.2",
        "copy_memory: return model noticeably worse, closes the gap after some time",
        "gap shrinks over training",
        f"true minus return model: {_fmt(early)} at 20 % of the budget (the 100 generations around it), "
        f"{_fmt(late)} at the end (finals)",
        verdict(ok),
    )


def _footnote14(c: _Claims) -> None:
    """Footnote 14: the optimum and the level reached."""
    final, add, verdict = c.final, c.add, _verdict
    episodes, last_n = c.episodes, c.last_n
    for cond in ("true_return", "return_model"):
        m, sd = final("copy_memory", cond)
        add(
            "fn. 14",
            f"copy_memory {cond}: 'an average reward of ca. -0.03' (optimum 0)",
            "-0.03 per step = -0.21 per episode; or -0.03 per episode",
            f"{_fmt(m / COPY_MEMORY_STEPS)} per step, {_fmt(m, sd)} per episode",
            verdict(ok := None if np.isnan(m) else m / COPY_MEMORY_STEPS >= -0.03 - 0.01),
            "holds means the per-step reading (-0.03 ± 0.01 or better)"
            + ("" if ok in (None, True) else "; " + WHY_NOT["per_step"]),
        )
    eval_tr = episodes[(episodes["task"] == "pendulum_xy") & (episodes["role"] == "eval")]
    for cond in ("true_return", "return_model"):
        e = eval_tr[eval_tr["condition"] == cond]
        if len(e):
            last = e.groupby("run", observed=True)["generation"].transform("max")
            e = e[e["generation"] > last - last_n]
        m, sd = (float(e["true_return"].mean()), float(e["true_return"].std())) if len(e) else (np.nan, np.nan)
        add(
            "fn. 14",
            f"pendulum_xy {cond}: about -400 (sd 200), as on the fully observable original",
            "-400 ± 200",
            f"{_fmt(m, sd)} (eval episodes of the last {last_n} generations, all seeds)",
            verdict(None if np.isnan(m) else abs(m + 400) <= 200),
        )


def _footnote15(c: _Claims) -> None:
    """Footnote 15: where the Copy Memory reward model and the memoryless policy sit."""
    final, add, verdict = c.final, c.add, _verdict
    per_run = c.per_run
    rw, rw_sd = final("copy_memory", "reward_model")
    runs = per_run[(per_run["task"] == "copy_memory") & (per_run["condition"] == "reward_model")]
    near = int(((runs["final"] - REWARD_MODEL_OPTIMUM).abs() <= 0.25).sum())
    add(
        "fn. 15",
        "copy_memory reward model: stuck at the local optimum -1 (1/2 in the second half)",
        "-1",
        f"{_fmt(rw, rw_sd)}; {near} of {len(runs)} runs within 0.25 of -1",
        verdict(ok := None if np.isnan(rw) else abs(rw - REWARD_MODEL_OPTIMUM) <= 0.25),
        "" if ok in (None, True) else WHY_NOT["local_optimum"],
    )
    nm, nm_sd = final("copy_memory", "no_memory")
    add(
        "fn. 15",
        "copy_memory no_memory: the best a memoryless policy can do is -1.25 (0 on the random half, 1/2 on the zeros)",
        "<= -1.25 (bound; not stated in the paper)",
        f"{_fmt(nm, nm_sd)}",
        verdict(None if np.isnan(nm) else nm <= MEMORYLESS_BOUND + 0.02),
        "a bound, so ours must not exceed it",
    )


def _section5_4(c: _Claims) -> None:
    """Section 5.4: preference rate and calibration."""
    add, verdict = c.add, _verdict
    summary, calibration = c.summary, c.calibration
    for (task, cond), g in summary[summary["preferences"] > 0].groupby(["task", "condition"], observed=True):
        rate = g["episodes"].sum() / g["preferences"].sum()
        add(
            "5.4",
            f"{task} {cond}: one preference per 13-15 episodes",
            "13-15",
            f"{rate:.1f} (pooled over {len(g)} runs; runs {g['preference_rate'].min():.1f}-{g['preference_rate'].max():.1f})",
            verdict(ok := 12.5 <= rate <= 15.5),
            "" if ok else WHY_NOT["rate"],
        )
    for (task, cond), g in calibration.groupby(["task", "condition"], observed=True):
        ece = float((g["n"] * (g["accuracy"] - g["confidence"]).abs()).sum() / g["n"].sum())
        worst = float((g["accuracy"] - g["confidence"]).abs().max())
        add(
            "5.4",
            f"{task} {cond}: 'far from calibrated' (figure 3)",
            "far from calibrated",
            f"expected calibration error {ece:.3f}, worst bin {worst:.3f}",
            verdict(ece >= 0.05),
            "holds means ECE >= 0.05 (bins weighted by their count)"
            + ("" if ece >= 0.05 else "; " + WHY_NOT["calibration"]),
        )


def _table1(c: _Claims) -> None:
    """Table 1 from the logs' metadata."""
    add, verdict = c.add, _verdict
    table1_rows = c.table1_rows
    for r in table1_rows:
        paper = PAPER_TABLE1.get((r["task"], r["variant"]))
        if paper is None:
            continue
        ok = int(r["params"]) == paper[0] and int(r["receptive_field_table1"]) == paper[1]
        add(
            "Table 1",
            f"{r['task']} {r['variant']}: parameters, receptive field",
            f"{paper[0]}, {paper[1]}",
            f"{r['params']}, {r['receptive_field_table1']} by Table 1's formula ({r['receptive_field']} steps really seen)",
            verdict(ok),
            "the built TCN has two convolutions per level (as the parameter counts need), so it sees 2(K-1)(2^L-1)+1 steps"
            if r["receptive_field"] != r["receptive_field_table1"]
            else "",
        )


def table1_rows(runs) -> list[dict]:
    """One dict per task and trained model variant from loaded runs' metadata (analysis.tables.load.Run)."""
    seen: dict[tuple[str, str], dict] = {}
    for r in runs:
        m = r.metadata
        variant = r.config["condition"]["model"]
        if variant and m.get("model_params"):
            seen.setdefault(
                (m["task"], variant),
                dict(
                    task=m["task"],
                    variant=variant,
                    params=m["model_params"],
                    receptive_field_table1=m["receptive_field_table1"],
                    receptive_field=m["receptive_field"],
                ),
            )
    return [seen[k] for k in sorted(seen)]
