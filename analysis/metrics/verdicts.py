"""A claim's statistics and the words of its verdict (for `analysis.metrics.claims`).

Every test gives `n` (runs per side), the `effect` (the quantity the claim is about, signed so that
the claim says it is positive: a difference of means, a level, a change), a 95 % percentile
bootstrap interval over seeds (`analysis.metrics.bootstrap`) and an exact p (`analysis.metrics.stats`).
At ALPHA = 0.05 the verdict reads:

    yes                        significant in the claimed direction (or, for a claimed equality,
                               the whole interval inside the margin)
    holds on means (p = ...)   the means point the claimed way, not significantly
    not decided (p = ...)      the means point the other way, not significantly
    no                         significant the other way
    n/a                        no runs to decide on

Tests:
    two_sample(a, b)           effect mean(a) - mean(b), claimed > 0; exact rank-sum p (unpaired runs)
    band(x, low, high)         effect mean(x), claimed inside [low, high]; exact signed-rank p against
                               the edge that decides (the nearer one when inside, the crossed one outside)
    equal(test, margin)        a claimed equality: |effect| <= margin, with the two-sided test's p
    paired(late, early)        effect mean(late - early) of the same runs; exact signed-rank p
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from analysis.metrics import bootstrap, stats

ALPHA = 0.05
NA = "n/a"


@dataclass(frozen=True)
class Test:
    n: str
    effect: float
    ci_low: float
    ci_high: float
    p: float
    verdict: str

    def columns(self) -> dict:
        return dict(
            n=self.n, effect=self.effect, ci_low=self.ci_low, ci_high=self.ci_high, p=self.p, verdict=self.verdict
        )


NONE = Test("0", np.nan, np.nan, np.nan, np.nan, NA)


def _clean(x) -> np.ndarray:
    x = np.asarray(x, dtype=np.float64)
    return x[np.isfinite(x)]


def p_text(p: float) -> str:
    return f"{p:.2g}"


def directional(effect: float, p: float) -> str:
    """The verdict of a claimed positive effect."""
    if not np.isfinite(effect):
        return NA
    if np.isfinite(p) and p < ALPHA:
        return "yes" if effect > 0 else "no"
    return f"holds on means (p = {p_text(p)})" if effect > 0 else f"not decided (p = {p_text(p)})"


def two_sample(a, b) -> Test:
    a, b = _clean(a), _clean(b)
    n = f"{len(a)} vs {len(b)}"
    if not len(a) or not len(b):
        return Test(n, np.nan, np.nan, np.nan, np.nan, NA)
    effect = float(a.mean() - b.mean())
    low, high = bootstrap.difference_interval(a, b)
    p = stats.rank_sum_p(a, b)
    return Test(n, effect, low, high, p, directional(effect, p))


def band(x, low: float = -np.inf, high: float = np.inf) -> Test:
    """The claim that the runs' mean lies in [low, high] (one edge may be infinite)."""
    x = _clean(x)
    if not len(x):
        return NONE
    m = float(x.mean())
    ci = bootstrap.mean_interval(x)
    inside = low <= m <= high
    if inside:
        edge = min((e for e in (low, high) if np.isfinite(e)), key=lambda e: abs(m - e))
    else:
        edge = low if m < low else high
    p = stats.signed_rank_p(x, edge)
    significant = np.isfinite(p) and p < ALPHA
    if inside:
        verdict = "yes" if significant else f"holds on means (p = {p_text(p)})"
    else:
        verdict = "no" if significant else f"not decided (p = {p_text(p)})"
    return Test(str(len(x)), m, *ci, p, verdict)


def equal(test: Test, margin: float) -> Test:
    """A claimed equality (effect within ±margin): yes when the whole interval is inside the margin,
    no when the difference is significant and the interval lies wholly outside it."""
    if not np.isfinite(test.effect) or not np.isfinite(margin):
        return Test(test.n, test.effect, test.ci_low, test.ci_high, test.p, NA)
    if -margin <= test.ci_low and test.ci_high <= margin:
        verdict = "yes"
    elif test.p < ALPHA and (test.ci_low > margin or test.ci_high < -margin):
        verdict = "no"
    elif abs(test.effect) <= margin:
        verdict = f"holds on means (p = {p_text(test.p)})"
    else:
        verdict = f"not decided (p = {p_text(test.p)})"
    return Test(test.n, test.effect, test.ci_low, test.ci_high, test.p, verdict)


def paired(late, early) -> Test:
    """late - early of the same runs (NaN pairs dropped): effect the mean change, signed-rank p."""
    late, early = np.asarray(late, dtype=np.float64), np.asarray(early, dtype=np.float64)
    d = late - early
    d = d[np.isfinite(d)]
    if not len(d):
        return NONE
    effect = float(d.mean())
    p = stats.signed_rank_p(d)
    return Test(f"{len(d)} runs, paired", effect, *bootstrap.mean_interval(d), p, directional(effect, p))
