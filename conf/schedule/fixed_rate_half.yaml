# fixed_rate at half the paper's observed rate: one preference per 28 training episodes.
defaults:
  - fixed_rate
  - _self_
episodes_per_preference: 28.0
