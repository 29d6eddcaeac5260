# @package _global_
# +experiment=feedback_shapes: binary pairs at twice the rate, one per 7 training episodes: as many
# pairwise comparisons as the rankings of 4 imply (6 per 42 episodes).
query:
  k: 2
schedule:
  episodes_per_preference: 7.0
