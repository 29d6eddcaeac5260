"""pbrl's synthetic oracle teacher as an imitation `PreferenceGatherer` (peer venv only).

pbrl's default teacher (`pbrl/feedback/teacher.py`, TeacherConfig: gamma 1, beta inf, no skip, no mistakes, no
equal band) prefers the episode with the higher true return; equal returns are a tie, trained on with target
0.5 (`pbrl/models/bradley_terry.py`: first 1.0, second 0.0, tie 0.5). The true return is the float32 rewards
summed in float64 (`pbrl.evolution.rollout.Episodes.returns`). SB3's vector envs keep rewards in float32 too, so
a fragment's ``rews`` are those same float32 numbers, and `OracleGatherer` sums them in float64.

imitation's preference for a pair is the probability that the FIRST fragment is better, so the oracle's
answers are 1.0 (first), 0.0 (second) and 0.5 (tie), as float32 (what `PreferenceDataset.push` requires).

imitation's own `SyntheticGatherer` is Boltzmann-rational by default (temperature 1: P = sigmoid(R_1 - R_2)).
Its documented setting ``SyntheticGatherer(temperature=0)`` (with the default ``discount_factor=1``) reduces
it to this oracle, ``(sign(R_1 - R_2) + 1) / 2``, except that it sums each fragment's float32 rewards in float32
(`imitation.data.rollout.discounted_sum`), so rounding can turn two equal returns into unequal ones or nearly
equal ones into a tie, where pbrl's float64 sums do not; `OracleGatherer` compares the float64 sums, as pbrl
does (`selfcheck` below: both agree wherever the returns differ by more than float32 rounding).

The task's return scale (`pbrl.config.TaskConfig.return_scale`, the teacher's s when teacher.return_scale is
null) only matters for a finite ``beta``: then, as pbrl's teacher, P(first) = 1 / (1 + exp(-beta (R_1 - R_2) / s))
and the answer is drawn (first or second, no ties) from ``rng``. The oracle (beta = inf) ignores s.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np
from imitation.algorithms.preference_comparisons import PreferenceGatherer

# pbrl's TaskConfig.return_scale per task (conf/task/*.yaml); recorded in the run summary.
RETURN_SCALE = {"copy_memory": 0.3, "pendulum_xy": 200.0}


def fragment_returns(fragment_pairs) -> tuple[np.ndarray, np.ndarray]:
    """(n,), (n,) float64: each fragment's rewards summed in float64."""
    r1 = np.array([np.sum(np.asarray(f1.rews), dtype=np.float64) for f1, _ in fragment_pairs], dtype=np.float64)
    r2 = np.array([np.sum(np.asarray(f2.rews), dtype=np.float64) for _, f2 in fragment_pairs], dtype=np.float64)
    return r1, r2


class OracleGatherer(PreferenceGatherer):
    """The higher true return of the fragment wins; equal returns are a tie (0.5).

    With whole-episode fragments a fragment's return is the episode's true return, which is what pbrl's
    teacher judges. ``on_answers(n)`` is called after each batch of n answers (the run counts preferences
    through it).
    """

    def __init__(
        self,
        beta: float = math.inf,
        return_scale: float = 1.0,
        rng: np.random.Generator | None = None,
        on_answers: Callable[[int], None] | None = None,
        custom_logger=None,
    ) -> None:
        super().__init__(rng=rng, custom_logger=custom_logger)
        if not math.isinf(beta) and rng is None:
            raise ValueError("a finite beta draws its answers: give an rng")
        self.beta, self.scale, self.on_answers = float(beta), float(return_scale), on_answers
        self.asked = 0
        self.ties = 0

    def labels(self, r1: np.ndarray, r2: np.ndarray) -> np.ndarray:
        diff = r1 - r2
        if math.isinf(self.beta):
            first = np.sign(diff)  # 1 first, -1 second, 0 tie
        else:
            p = 1.0 / (1.0 + np.exp(-self.beta * diff / self.scale))
            first = np.where(self.rng.random(diff.shape[0]) < p, 1.0, -1.0)
        return ((first + 1.0) / 2.0).astype(np.float32)

    def __call__(self, fragment_pairs: Sequence) -> np.ndarray:
        r1, r2 = fragment_returns(fragment_pairs)
        prefs = self.labels(r1, r2)
        self.asked += len(prefs)
        self.ties += int(np.count_nonzero(prefs == 0.5))
        self.logger.record("oracle/ties", float(np.mean(prefs == 0.5)) if len(prefs) else 0.0)
        if self.on_answers is not None:
            self.on_answers(len(prefs))
        return prefs


def selfcheck(n: int = 2000, steps: int = 7, seed: int = 0) -> dict:
    """OracleGatherer against SyntheticGatherer(temperature=0) on random float32 fragments, exact ties and
    reordered rewards included: they must agree wherever the returns differ by more than float32 rounding."""
    from imitation.algorithms.preference_comparisons import SyntheticGatherer
    from imitation.data.types import TrajectoryWithRew

    rng = np.random.default_rng(seed)
    rews = rng.normal(size=(n, 2, steps)).astype(np.float32)
    rews[: n // 10, 1] = rews[: n // 10, 0]  # exact ties
    rews[n // 10 : n // 5, 1] = rews[n // 10 : n // 5, 0][:, ::-1]  # the same rewards reordered: float32 ties
    obs = np.zeros((steps + 1, 1), dtype=np.float32)
    acts = np.zeros((steps, 1), dtype=np.float32)
    pairs = [
        tuple(TrajectoryWithRew(obs=obs, acts=acts, infos=None, terminal=True, rews=rews[i, j]) for j in range(2))
        for i in range(n)
    ]
    ours = OracleGatherer()(pairs)
    theirs = SyntheticGatherer(temperature=0, rng=np.random.default_rng(seed))(pairs)
    r1, r2 = fragment_returns(pairs)
    clear = np.abs(r1 - r2) > 1e-5 * np.maximum(1.0, np.abs(r1))  # well beyond float32 rounding of a sum
    agree_where_clear = bool(np.array_equal(ours[clear], np.asarray(theirs)[clear]))
    return {
        "pairs": n,
        "agree": int(np.count_nonzero(ours == theirs)),
        "agree_where_returns_clearly_differ": agree_where_clear,
        "clearly_different_pairs": int(np.count_nonzero(clear)),
        "ties_ours": int(np.count_nonzero(ours == 0.5)),
        "ties_synthetic_gatherer": int(np.count_nonzero(np.asarray(theirs) == 0.5)),
    }


if __name__ == "__main__":
    import json

    print(json.dumps(selfcheck()))
