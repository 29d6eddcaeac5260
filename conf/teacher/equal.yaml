# B-Pref's equal teacher: a tie when |G_a - G_b| < eps_equal * s (s = the task's return scale).
defaults:
  - oracle
  - _self_
name: equal
eps_equal: 0.1
