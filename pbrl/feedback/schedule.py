"""How many preferences a generation asks (config group `schedule`). docs/method.md, "Query schedule".

early_stopping (the paper gives no formula): ask one at a time; before a preference joins the
    buffer it tests the model, which has not seen it; stop once the model has predicted `patience`
    fresh ones in a row correctly, or after `max_per_generation` asks. A tie, a skip or a miss
    starts the count again.
    Unbiased with hard queries: the streak must measure how well the model predicts the behaviour
    at large, and the pairs a disagreement or entropy query picks are by construction the ones it
    gets wrong most. So with any query but uniform, asks alternate between a uniformly drawn probe
    pair (first) and the query method's pick, and only probes count toward the streak; both are
    real preferences that join the buffer. With query=uniform every ask is a probe (the paper).
fixed_rate: one preference per `episodes_per_preference` training episodes: after a generation
    that brings the run to E training episodes, floor(E / episodes_per_preference) in all.
anneal: rl-teacher's label annealer (Christiano et al. 2017's code), with E_max = budget.episodes,
    L = schedule.total and p = schedule.pretrain / L: after E training episodes,
    floor(L * (p + (1 - p) * (1 - 0.01^(E / E_max)))) in all; `pretrain` are asked at once.
fixed_rate and anneal ask whatever the query method picks; none of their asks is a probe.
The formulas are `pbrl.config.owed` (validate bounds anneal's first generation with them).
A plan is rebuilt every generation from the loop's counters, so it has no state to checkpoint.
"""

from __future__ import annotations

from pbrl.config import RunConfig, owed


class Plan:
    """One generation's asking: `more()` before each ask, `probe()` says whether it is a uniform
    probe, `record(hit, probe)` after it. `decision` and `streak` are logged with the round."""

    def __init__(self, cfg: RunConfig, preferences: int, train_episodes: int):
        s = cfg.schedule
        self.name, self.patience, self.max = s.name, s.patience, s.max_per_generation
        self.alternate = cfg.query.name != "uniform"
        target = owed(cfg, train_episodes)
        self.quota = None if target is None else max(0, target - preferences)
        self.asked = self.streak = 0

    def more(self) -> bool:
        if self.quota is not None:
            return self.asked < self.quota
        return self.streak < self.patience and self.asked < self.max

    def probe(self) -> bool:
        if self.quota is not None:
            return False
        return not self.alternate or self.asked % 2 == 0

    def record(self, hit: float, probe: bool) -> None:
        self.asked += 1
        if probe or self.quota is not None:
            self.streak = self.streak + 1 if hit == 1.0 else 0

    @property
    def decision(self) -> str:
        if self.quota is not None:
            return self.name
        return "patience" if self.streak >= self.patience else "max_per_generation"
