# B-Pref's mistake teacher: the oracle's first/second is flipped with probability eps_mistake (ties are not).
#   teacher=mistake teacher.eps_mistake=0.25
defaults:
  - oracle
  - _self_
name: mistake
eps_mistake: 0.1
