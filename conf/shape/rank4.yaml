# @package _global_
# +experiment=feedback_shapes: rankings of 4 episodes, one per 42 training episodes (a ranking of 4
# counts as 3 preferences: its Plackett-Luce stages), learned with the full Plackett-Luce likelihood.
query:
  k: 4
train:
  ranking_loss: plackett_luce
schedule:
  episodes_per_preference: 42.0
