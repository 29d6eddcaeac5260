# B-Pref's mistake teacher: the oracle's first/second is flipped with probability eps_mistake (ties are not).
#   teacher=mistake teacher.eps_mistake=0.25
name: mistake
eps_mistake: 0.1
