# B-Pref's mistake teacher with a quarter of the answers flipped (the thesis the paper cites
# reports ~25 % wrong preferences were fine): teacher=mistake teacher.eps_mistake=0.25, as a preset.
defaults:
  - mistake
  - _self_
eps_mistake: 0.25
