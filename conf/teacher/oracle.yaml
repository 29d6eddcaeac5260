# B-Pref's oracle (the paper's teacher): the higher true return wins, equal returns are a tie.
# Keys (pbrl/feedback/teacher.py, applied in this order): gamma, skip_below, beta, eps_mistake, eps_equal;
# return_scale null = the task's task.return_scale.
name: oracle
gamma: 1.0
skip_below: null
beta: .inf
return_scale: null
eps_mistake: 0.0
eps_equal: 0.0
