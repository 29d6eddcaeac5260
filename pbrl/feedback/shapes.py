"""Query shapes beyond the binary pair (issue 24; README "Rankings and graded preferences").

    ranking.py  a ranking of K episodes (order, ties, top-m), the oracle's, implied pairs, Kendall's tau
    teacher.py  the synthetic teacher's ranking (B-Pref's knobs; Gumbel noise draws Plackett-Luce)
    query.py    which K episodes: uniform sets, ensemble disagreement, entropy over the ranking
    loop.py     a generation's ranking queries, logged on /ranking, and the training round
    model.py    RankingModel (Plackett-Luce or its implied pairs) and GradedModel (ordinal likelihood)
    grades.py   graded pairs: thresholds, names, signed grades, strength-weighted accuracy

The likelihoods are in pbrl/models/plackett_luce.py and pbrl/models/ordinal.py.
"""

# Choices of issue 24, written into a log's metadata `choices` when the run uses them (pbrl/loop.py).
CHOICES = {
    "ranking_likelihood": "Plackett-Luce on predicted returns; ties: the tied episodes share a stage whose target is uniform over them (the Bradley-Terry tie target 0.5 for K = 2); top-m: unranked episodes stay in every stage's denominator",
    "ranking_steps": "train.steps_per_preference steps per preference-equivalent answered: a ranking of K counts K - 1, a top-m one m",
    "ranking_hit": "a ranking's fresh prediction is a hit for early stopping when every implied (non-tie) pair is predicted right",
    "ranking_mistake": "eps_mistake swaps two neighbouring tie groups drawn uniformly; eps_equal ties neighbours in the answered order (single linkage)",
}
GRADE_CHOICES = {
    "graded_likelihood": "cumulative-logit (proportional odds) model of the signed grade on R_a - R_b, learned cutpoints per member started at 1, 2, .., G",
    "grades": "teacher.grades thresholds in units of the return scale on |G_a - G_b|: below the first equal, then one grade per threshold reached",
}


def choices(cfg) -> dict[str, str]:
    """The entries a run adds to CHOICES: none for pairs without grades (the default)."""
    return {**(CHOICES if cfg.query.k > 2 else {}), **(GRADE_CHOICES if cfg.teacher.grades else {})}
