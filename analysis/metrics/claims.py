"""The paper's claims beside ours: each row a claim of sections 3.1, 4.4, 5.1-5.4, footnotes 14-15 or
Table 1, with the paper's number or ordering, ours from the logs, and the claim's statistics.

`claims(episodes, summary, generations, calibration, table1)` -> one row per claim (COLUMNS): n (runs per
side), effect (signed so that the claim says it is positive: a difference of means, a level, a change),
ci_low / ci_high (95 % percentile bootstrap over seeds, `analysis.metrics.bootstrap`), p (exact: rank-sum
between conditions, signed-rank for a level or for the paired early/late change of the same runs,
`analysis.metrics.stats`) and the verdict (`analysis.metrics.verdicts`: yes = significant at 0.05 the
claimed way; "holds on means (p = ...)"; "not decided (p = ...)"; no = significant the other way). A claim
whose runs are missing says so (n/a) instead of guessing. "Final" is `analysis.metrics.final`'s (the
mean-of-best-8 averaged over each run's last 100 generations), then mean ± sd over the seeds of a condition.

The rows added for issue 29, and what they test:
    5.3  pendulum_xy: two reward-model runs reach the return model's level: the count of reward-model runs
         whose final is at or above the return-model runs' median final (and, in the text, at or above
         their worst); yes when exactly 2.
    5.4  Pendulum-xy's return model has the higher accuracy and the lower loss (runs' values, rank-sum
         between tasks), and the true return's advantage, relative (true - return model) / |true| of the
         finals' means, is smaller there (effect: copy_memory's minus pendulum_xy's).
    4.4  fresh accuracy and training loss almost constant: per run, the mean over the last 10 % of its
         generations minus that over the first 10 %; yes when the interval lies within ±10 % of the early mean.
    3.1  the preference rate nearly constant: training episodes per preference in the same two windows, same rule.

`missing(identity)` says which runs the claims need that a folder lacks: both tasks with each of the
four conditions, each condition a single group of seeds (`analysis.tables.groups`); the report shows the
claims only when nothing is missing.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from analysis.metrics import bootstrap, stats, verdicts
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
COLUMNS = ["section", "claim", "paper", "pbrl", "n", "effect", "ci_low", "ci_high", "p", "verdict", "note"]
EQUAL_MARGIN = 0.10  # a claimed equality ("almost equal", "almost constant"): within 10 % of the reference
EDGE = 0.10  # early and late: the first and the last 10 % of a run's generations
PER_STEP_LEVEL = -0.04  # footnote 14 read per step, -0.03 with 0.01 for the GA's noise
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
    for section in (
        _figure2_and_sections_5_1_to_5_3,
        _section5_2,
        _footnote14,
        _footnote15,
        _outliers5_3,
        _section5_4,
        _metrics5_4,
        _constant4_4,
        _rate3_1,
        _table1,
    ):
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

    def finals_of(self, task: str, cond: str) -> np.ndarray:
        """The finals of a condition's runs, one per run."""
        p = self.per_run
        return p.loc[(p["task"] == task) & (p["condition"] == cond), "final"].to_numpy(dtype=np.float64)

    def summary_of(self, task: str, cond: str, column: str) -> np.ndarray:
        """One value per run of a `summary` column (empty when the column or the runs are missing)."""
        s = self.summary
        if column not in s:
            return np.array([])
        return s.loc[(s["task"] == task) & (s["condition"] == cond), column].to_numpy(dtype=np.float64)

    def add(self, section, claim, paper, ours, test: verdicts.Test, note="", verdict: str | None = None):
        cols = test.columns() | ({} if verdict is None else {"verdict": verdict})
        self.rows.append(dict(section=section, claim=claim, paper=paper, pbrl=ours, **cols, note=note))


def _ordering_test(c: _Claims, task: str, want: list[str]) -> tuple[verdicts.Test, str]:
    """The claimed ordering as its adjacent pairs: yes when every pair is significant in order, no when
    one is significantly reversed; effect, interval and p are those of the weakest pair (largest p)."""
    tests = [
        (f"{a} - {b}", verdicts.two_sample(c.finals_of(task, a), c.finals_of(task, b))) for a, b in zip(want, want[1:])
    ]
    if any(not np.isfinite(t.effect) for _, t in tests):
        return verdicts.Test("/".join(str(len(c.finals_of(task, w))) for w in want), *[np.nan] * 4, verdicts.NA), ""
    name, weakest = max(tests, key=lambda nt: nt[1].p)
    words = [t.verdict for _, t in tests]
    if all(w == "yes" for w in words):
        verdict = "yes"
    elif "no" in words:
        verdict = "no"
    elif all(t.effect > 0 for _, t in tests):
        verdict = f"holds on means (p = {verdicts.p_text(weakest.p)})"
    else:
        verdict = f"not decided (p = {verdicts.p_text(weakest.p)})"
    n = "/".join(str(len(c.finals_of(task, w))) for w in want)
    return verdicts.Test(n, weakest.effect, weakest.ci_low, weakest.ci_high, weakest.p, verdict), name


def _figure2_and_sections_5_1_to_5_3(c: _Claims) -> None:
    """Figure 2's orderings and the two-condition comparisons of sections 5.1 and 5.3."""
    want = ["true_return", "return_model", "reward_model", "no_memory"]
    for task in TASKS:
        text, _ = _ordering(c.per_run, task)
        test, weakest = _ordering_test(c, task, want)
        c.add(
            "Fig. 2",
            f"{task}: final ordering of the conditions",
            " > ".join(want) + " (figure 2)",
            text,
            test,
            f"effect, interval, p: the weakest adjacent pair ({weakest})" if weakest else "",
        )
        tr, nm, rw = (c.finals_of(task, k) for k in ("true_return", "no_memory", "reward_model"))
        c.add(
            "5.1",
            f"{task}: memory matters (true return, H vs H = 1)",
            "memory drastically better",
            f"{_fmt(_mean(tr))} vs {_fmt(_mean(nm))}",
            verdicts.two_sample(tr, nm),
            "effect: true_return - no_memory",
        )
        test = verdicts.two_sample(rw, nm)
        c.add(
            "5.3",
            f"{task}: reward model with memory beats memoryless with true return",
            "reward model (memory) > no_memory (true return)",
            f"{_fmt(_mean(rw))} vs {_fmt(_mean(nm))}",
            test,
            "effect: reward_model - no_memory"
            + ("" if test.verdict in ("yes", "n/a") else "; " + WHY_NOT["reward_vs_memoryless"]),
        )


def _mean(x) -> float:
    x = np.asarray(x, dtype=np.float64)
    return float(np.nanmean(x)) if np.isfinite(x).any() else np.nan


def _window_means(g: pd.DataFrame, value: str, lo: float, hi: float) -> pd.Series:
    """Per run: the mean of `value` over its generations g with lo <= g / (its last generation + 1) < hi."""
    if value not in g:
        return pd.Series(dtype=np.float64)
    span = g.groupby("run", observed=True)["generation"].transform("max") + 1
    frac = g["generation"] / span
    return g[(frac >= lo) & (frac < hi)].groupby("run", observed=True)[value].mean()


def _section5_2(c: _Claims) -> None:
    """Section 5.2: Pendulum-xy almost equal; Copy Memory closes the gap."""
    tr, rm = c.finals_of("pendulum_xy", "true_return"), c.finals_of("pendulum_xy", "return_model")
    margin = EQUAL_MARGIN * abs(_mean(tr))
    c.add(
        "5.2",
        "pendulum_xy: return model almost equally good as the true return",
        "almost equal",
        f"return model {_fmt(_mean(rm), np.nanstd(rm, ddof=1) if len(rm) > 1 else None)} vs true return "
        f"{_fmt(_mean(tr), np.nanstd(tr, ddof=1) if len(tr) > 1 else None)}",
        verdicts.equal(verdicts.two_sample(tr, rm), margin),
        f"effect: true_return - return_model; an equality: yes when the interval lies within ±{EQUAL_MARGIN:.0%} of "
        f"the true return's mean (±{_fmt(margin)}), no when the gap is significant and the interval lies beyond it",
    )
    g = c.generations[c.generations["task"] == "copy_memory"]
    gen = int(round(0.2 * g["generation"].max())) if len(g) else 0
    early = (
        g[(g["generation"] >= gen - 50) & (g["generation"] <= gen + 50)]
        .groupby("run", observed=True)["mean_best8"]
        .mean()
    )
    p = c.per_run[c.per_run["task"] == "copy_memory"].set_index("run")
    gain = (p["final"] - early.reindex(p.index)).groupby(p["condition"], observed=True)
    gains = {k: v.to_numpy(dtype=np.float64) for k, v in gain}
    rm_gain, tr_gain = gains.get("return_model", np.array([])), gains.get("true_return", np.array([]))
    e_gap = _mean(early.reindex(p.index[p["condition"] == "true_return"])) - _mean(
        early.reindex(p.index[p["condition"] == "return_model"])
    )
    l_gap = c.final("copy_memory", "true_return")[0] - c.final("copy_memory", "return_model")[0]
    c.add(
        "5.2",
        "copy_memory: return model noticeably worse, closes the gap after some time",
        "gap shrinks over training",
        f"true minus return model: {_fmt(e_gap)} at 20 % of the budget (the 100 generations around it), "
        f"{_fmt(l_gap)} at the end (finals)",
        verdicts.two_sample(rm_gain, tr_gain),
        "effect: how much the gap shrank = the return model's runs' gain (final - the 20 % window) minus the true return's",
    )


def _footnote14(c: _Claims) -> None:
    """Footnote 14: the optimum and the level reached."""
    for cond in ("true_return", "return_model"):
        f = c.finals_of("copy_memory", cond)
        m, sd = c.final("copy_memory", cond)
        test = verdicts.band(f / COPY_MEMORY_STEPS, PER_STEP_LEVEL, np.inf)
        c.add(
            "fn. 14",
            f"copy_memory {cond}: 'an average reward of ca. -0.03' (optimum 0)",
            "-0.03 per step = -0.21 per episode; or -0.03 per episode",
            f"{_fmt(m / COPY_MEMORY_STEPS)} per step, {_fmt(m, sd)} per episode",
            test,
            f"effect: the runs' mean reward per step (final / 7); holds means {PER_STEP_LEVEL} (-0.03 - 0.01) or better"
            + ("" if test.verdict.startswith(("yes", "holds", "n/a")) else "; " + WHY_NOT["per_step"]),
        )
    ev = c.episodes[(c.episodes["task"] == "pendulum_xy") & (c.episodes["role"] == "eval")]
    for cond in ("true_return", "return_model"):
        e = ev[ev["condition"] == cond]
        if len(e):
            last = e.groupby("run", observed=True)["generation"].transform("max")
            e = e[e["generation"] > last - c.last_n]
        m, sd = (float(e["true_return"].mean()), float(e["true_return"].std())) if len(e) else (np.nan, np.nan)
        per_run = e.groupby("run", observed=True)["true_return"].mean().to_numpy() if len(e) else []
        c.add(
            "fn. 14",
            f"pendulum_xy {cond}: about -400 (sd 200), as on the fully observable original",
            "-400 ± 200",
            f"{_fmt(m, sd)} (eval episodes of the last {c.last_n} generations, all seeds)",
            verdicts.band(per_run, -600.0, -200.0),
            f"effect: the runs' mean eval return over their last {c.last_n} generations, claimed within -400 ± 200",
        )


def _footnote15(c: _Claims) -> None:
    """Footnote 15: where the Copy Memory reward model and the memoryless policy sit."""
    rw, rw_sd = c.final("copy_memory", "reward_model")
    runs = c.finals_of("copy_memory", "reward_model")
    near = int((np.abs(runs - REWARD_MODEL_OPTIMUM) <= 0.25).sum())
    test = verdicts.band(runs, REWARD_MODEL_OPTIMUM - 0.25, REWARD_MODEL_OPTIMUM + 0.25)
    c.add(
        "fn. 15",
        "copy_memory reward model: stuck at the local optimum -1 (1/2 in the second half)",
        "-1",
        f"{_fmt(rw, rw_sd)}; {near} of {len(runs)} runs within 0.25 of -1",
        test,
        "effect: the runs' mean final, claimed within -1 ± 0.25"
        + ("" if test.verdict.startswith(("yes", "holds", "n/a")) else "; " + WHY_NOT["local_optimum"]),
    )
    nm, nm_sd = c.final("copy_memory", "no_memory")
    c.add(
        "fn. 15",
        "copy_memory no_memory: the best a memoryless policy can do is -1.25 (0 on the random half, 1/2 on the zeros)",
        "<= -1.25 (bound; not stated in the paper)",
        f"{_fmt(nm, nm_sd)}",
        verdicts.band(c.finals_of("copy_memory", "no_memory"), -np.inf, MEMORYLESS_BOUND + 0.02),
        "a bound, so ours must not exceed it (-1.23 allows for the GA's noise); effect: the runs' mean final",
    )


def _outliers5_3(c: _Claims) -> None:
    """Section 5.3: two Pendulum-xy reward-model runs converged to the return model's level."""
    rw, rm = c.finals_of("pendulum_xy", "reward_model"), c.finals_of("pendulum_xy", "return_model")
    ok = len(rw) and len(rm)
    at_median = int((rw >= np.median(rm)).sum()) if ok else 0
    at_worst = int((rw >= rm.min()).sum()) if ok else 0
    count = lambda x, y: (x >= np.median(y, axis=1)[:, None]).sum(axis=1)
    ci = bootstrap.interval(count, rw, rm) if ok else (np.nan, np.nan)
    top2 = np.sort(rw)[-2:] if ok else rw
    p = stats.rank_sum_p(top2, rm) if ok else np.nan
    test = verdicts.Test(f"{len(rw)} vs {len(rm)}", float(at_median) if ok else np.nan, *ci, p, "n/a")
    c.add(
        "5.3",
        "pendulum_xy: two reward-model runs converge to the return model's level",
        "2 outliers at the return model's level",
        f"{at_median} of {len(rw)} reward-model runs at or above the return model's median final"
        + (
            f" ({_fmt(float(np.median(rm)))}); {at_worst} at or above its worst ({_fmt(float(rm.min()))})" if ok else ""
        ),
        test,
        "effect: the count at or above the return model's median final (interval: bootstrap of that count); yes when "
        "exactly 2; p: rank-sum of the two best reward-model runs against the return-model runs (large: at its level)",
        verdict=verdicts.NA if not ok else ("yes" if at_median == 2 else "no"),
    )


def _section5_4(c: _Claims) -> None:
    """Section 3.1's preference rate (listed under 5.4, where the schedule is discussed) and Figure 3's calibration."""
    summary, calibration = c.summary, c.calibration
    for (task, cond), g in summary[summary["preferences"] > 0].groupby(["task", "condition"], observed=True):
        rate = g["episodes"].sum() / g["preferences"].sum()
        test = verdicts.band(g["preference_rate"], 12.5, 15.5)
        c.add(
            "5.4",
            f"{task} {cond}: one preference per 13-15 episodes",
            "13-15",
            f"{rate:.1f} (pooled over {len(g)} runs; runs {g['preference_rate'].min():.1f}-{g['preference_rate'].max():.1f})",
            test,
            "effect: the runs' mean rate, claimed within 12.5-15.5"
            + ("" if test.verdict.startswith(("yes", "holds")) else "; " + WHY_NOT["rate"]),
        )
    for (task, cond), g in calibration.groupby(["task", "condition"], observed=True):
        ece = float((g["n"] * (g["accuracy"] - g["confidence"]).abs()).sum() / g["n"].sum())
        worst = float((g["accuracy"] - g["confidence"]).abs().max())
        runs = int(g["runs"].iloc[0]) if "runs" in g else 0
        c.add(
            "5.4",
            f"{task} {cond}: 'far from calibrated' (figure 3)",
            "far from calibrated",
            f"expected calibration error {ece:.3f}, worst bin {worst:.3f}",
            verdicts.Test(str(runs), ece, np.nan, np.nan, np.nan, "n/a"),
            "effect: ECE (bins weighted by their count) of all runs' predictions pooled, no interval or p; holds means ECE >= 0.05"
            + ("" if ece >= 0.05 else "; " + WHY_NOT["calibration"]),
            verdict="yes" if ece >= 0.05 else "no",
        )


def _relative_gap(tr: np.ndarray, rm: np.ndarray) -> np.ndarray:
    """(mean true - mean return model) / |mean true| per resample: rows are resamples."""
    t = tr.mean(axis=-1)
    return (t - rm.mean(axis=-1)) / np.abs(t)


def _metrics5_4(c: _Claims) -> None:
    """Section 5.4: Pendulum-xy has the higher accuracy, the lower loss and the smaller advantage of the true return."""
    acc = {t: c.summary_of(t, "return_model", "accuracy") for t in TASKS}
    loss = {t: c.summary_of(t, "return_model", "loss") for t in TASKS}
    c.add(
        "5.4",
        "return model: higher accuracy in pendulum_xy than in copy_memory",
        "accuracy higher in Pendulum-xy",
        f"{_fmt(_mean(acc['pendulum_xy']))} vs {_fmt(_mean(acc['copy_memory']))}",
        verdicts.two_sample(acc["pendulum_xy"], acc["copy_memory"]),
        "effect: pendulum_xy - copy_memory of the runs' accuracy (all of a run's queries, before training on them)",
    )
    c.add(
        "5.4",
        "return model: lower training loss in pendulum_xy than in copy_memory",
        "loss lower in Pendulum-xy",
        f"{_fmt(_mean(loss['pendulum_xy']))} vs {_fmt(_mean(loss['copy_memory']))}",
        verdicts.two_sample(loss["copy_memory"], loss["pendulum_xy"]),
        "effect: copy_memory - pendulum_xy of the runs' mean training loss",
    )
    tr = {t: c.finals_of(t, "true_return") for t in TASKS}
    rm = {t: c.finals_of(t, "return_model") for t in TASKS}
    if all(len(v) for v in (*tr.values(), *rm.values())):
        rel = {t: float(_relative_gap(tr[t], rm[t])) for t in TASKS}
        effect = rel["copy_memory"] - rel["pendulum_xy"]
        ci = bootstrap.interval(
            lambda a, b, x, y: _relative_gap(a, b) - _relative_gap(x, y),
            tr["copy_memory"],
            rm["copy_memory"],
            tr["pendulum_xy"],
            rm["pendulum_xy"],
        )
        short = {t: (tr[t].mean() - rm[t]) / abs(tr[t].mean()) for t in TASKS}
        p = stats.rank_sum_p(short["copy_memory"], short["pendulum_xy"])
        test = verdicts.Test(
            " / ".join(f"{len(tr[t])}+{len(rm[t])}" for t in TASKS), effect, *ci, p, verdicts.directional(effect, p)
        )
        text = "; ".join(f"{t} {rel[t]:.3g}" for t in TASKS)
    else:
        test, text = verdicts.NONE, "no runs"
    c.add(
        "5.4",
        "the true return's advantage over the return model is smaller in pendulum_xy",
        "smaller in Pendulum-xy",
        f"relative gap (true - return model) / |true|: {text}",
        test,
        "effect: copy_memory's relative gap - pendulum_xy's (finals' means; interval: bootstrap over the seeds of all four "
        "conditions); p: rank-sum of the return-model runs' own shortfalls (true mean - final) / |true mean| between tasks; "
        "n: true-return + return-model runs per task",
    )


def _early_late(c: _Claims, task: str, cond: str, value: str) -> tuple[pd.Series, pd.Series]:
    g = c.generations[(c.generations["task"] == task) & (c.generations["condition"] == cond)]
    early = _window_means(g, value, 0.0, EDGE)
    late = _window_means(g, value, 1.0 - EDGE, 1.0)
    return early, late.reindex(early.index)


def _constant_row(
    c: _Claims, section: str, claim: str, paper: str, early: pd.Series, late: pd.Series, what: str
) -> None:
    margin = EQUAL_MARGIN * abs(_mean(early))
    test = verdicts.equal(verdicts.paired(late, early), margin)
    c.add(
        section,
        claim,
        paper,
        f"{_fmt(_mean(early))} in the first {EDGE:.0%} of generations, {_fmt(_mean(late))} in the last {EDGE:.0%}"
        if len(early)
        else "no runs",
        test,
        f"effect: late - early of {what}, per run (exact signed-rank p of the paired changes); nearly constant: yes when the "
        f"interval lies within ±{EQUAL_MARGIN:.0%} of the early mean (±{_fmt(margin)})",
    )


def _constant4_4(c: _Claims) -> None:
    """Section 4.4: the model metrics were almost constant while training."""
    for task in TASKS:
        for cond in ("return_model", "reward_model"):
            for value, words in (("accuracy", "fresh accuracy"), ("loss", "training loss")):
                early, late = _early_late(c, task, cond, value)
                _constant_row(
                    c,
                    "4.4",
                    f"{task} {cond}: {words} almost constant while training",
                    "almost constant",
                    early,
                    late,
                    f"the run's mean {words} per generation",
                )


def _rate3_1(c: _Claims) -> None:
    """Section 3.1: the schedule produced nearly constant rates of one preference per 13-15 episodes."""
    g = c.generations.sort_values(["run", "generation"])
    if {"episodes", "queries"} <= set(g.columns):
        g = g.assign(_eps=g.groupby("run", observed=True)["episodes"].diff().fillna(g["episodes"]))
    for task in TASKS:
        for cond in ("return_model", "reward_model"):
            sub = g[(g["task"] == task) & (g["condition"] == cond)]
            early = late = pd.Series(dtype=np.float64)
            if "_eps" in sub and len(sub):
                span = sub.groupby("run", observed=True)["generation"].transform("max") + 1
                frac = sub["generation"] / span
                rate = lambda w: (
                    w.groupby("run", observed=True)["_eps"].sum() / w.groupby("run", observed=True)["queries"].sum()
                )
                early = rate(sub[frac < EDGE]).replace(np.inf, np.nan)
                late = rate(sub[frac >= 1.0 - EDGE]).replace(np.inf, np.nan).reindex(early.index)
            _constant_row(
                c,
                "3.1",
                f"{task} {cond}: nearly constant preference rate",
                "nearly constant (13-15 episodes per preference)",
                early,
                late,
                "training episodes per preference within the window",
            )


def _table1(c: _Claims) -> None:
    """Table 1 from the logs' metadata."""
    for r in c.table1_rows:
        paper = PAPER_TABLE1.get((r["task"], r["variant"]))
        if paper is None:
            continue
        ok = int(r["params"]) == paper[0] and int(r["receptive_field_table1"]) == paper[1]
        c.add(
            "Table 1",
            f"{r['task']} {r['variant']}: parameters, receptive field",
            f"{paper[0]}, {paper[1]}",
            f"{r['params']}, {r['receptive_field_table1']} by Table 1's formula ({r['receptive_field']} steps really seen)",
            verdicts.Test("1", float(r["params"]), np.nan, np.nan, np.nan, "n/a"),
            "exact, from the metadata (effect: the parameters)"
            + (
                "; the built TCN has two convolutions per level (as the parameter counts need), so it sees 2(K-1)(2^L-1)+1 steps"
                if r["receptive_field"] != r["receptive_field_table1"]
                else ""
            ),
            verdict="yes" if ok else "no",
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
