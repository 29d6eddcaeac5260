# B-Pref's myopic teacher: judges sum_t gamma^(T-t) r_t, the last step weighing 1
# (Pendulum-xy's 200 steps: the last ~20 count; Copy Memory's 7: the first step weighs 0.53).
name: myopic
gamma: 0.9
