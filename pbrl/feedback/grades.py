"""Graded pairs (`teacher.grades`): how strong a preference is (section 5.4 of the paper).

thresholds t_1 < .. < t_G (G = 1 .. 3), in units of the teacher's return scale s, bucket the
judged return difference |G_a - G_b| / s: below t_1 the answer is "equal" (a tie), from t_g on it
is grade g (1 = weakest). The names of the grades, weakest first, depend only on G:

    G = 1: better;  G = 2: better, much better;  G = 3: slightly better, better, much better.

An answer's signed grade (what pbrl/models/ordinal.py learns from; `pbrl.models.shaped.signed`) is +g for
"first", -g for "second" and 0 for a tie. A strength-weighted accuracy weighs each answered, non-tie pair by its grade.
"""

from __future__ import annotations

import numpy as np

NAMES = {1: ("better",), 2: ("better", "much better"), 3: ("slightly better", "better", "much better")}
EQUAL = "equal"


def names(n_grades: int) -> tuple[str, ...]:
    """The grades' names, weakest first."""
    return NAMES[n_grades]


def bucket(abs_diff: np.ndarray | float, thresholds: list[float], scale: float) -> np.ndarray:
    """|G_a - G_b| (n,) -> grades (n,) int64 in 0 .. G: how many thresholds t_g * scale it reaches (0 = equal)."""
    edges = np.asarray(thresholds, dtype=np.float64) * scale
    return np.searchsorted(edges, np.asarray(abs_diff, dtype=np.float64), side="right").astype(np.int64)


def graded(label: str, diff: float, thresholds: list[float], scale: float) -> tuple[str, int]:
    """A pair's label (first | second | tie | skip) and judged difference -> (label, grade): a
    preference below the first threshold becomes a tie, a tie or skip has grade 0."""
    if label not in ("first", "second"):
        return label, 0
    grade = int(bucket(abs(diff), thresholds, scale))
    return (label, grade) if grade > 0 else ("tie", 0)


def weighted_accuracy(correct: np.ndarray, grades: np.ndarray) -> float:
    """sum(grade * correct) / sum(grade) over the pairs with a finite `correct` and a grade >= 1 (NaN if none)."""
    c, w = np.asarray(correct, dtype=np.float64), np.asarray(grades, dtype=np.float64)
    keep = np.isfinite(c) & (w > 0)
    return float((c[keep] * w[keep]).sum() / w[keep].sum()) if keep.any() else float("nan")
