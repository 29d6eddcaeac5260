# rl-teacher's label annealer: after E training episodes, floor(L (p + (1 - p)(1 - 0.01^(E / E_max))))
# preferences in all, L = total, p = pretrain / L, E_max = budget.episodes (the schema's defaults: total 1000, pretrain 32).
name: anneal
