# B-Pref's stochastic teacher: prefers a with P = 1 / (1 + exp(-beta (G_a - G_b) / s)),
# s = the task's return scale, so a difference of one typical spread is answered right 73 % of the time.
name: stochastic
beta: 1.0
