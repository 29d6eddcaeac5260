# B-Pref's equal teacher: a tie when |G_a - G_b| < eps_equal * s (s = the task's return scale).
name: equal
eps_equal: 0.1
