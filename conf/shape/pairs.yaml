# @package _global_
# +experiment=feedback_shapes: binary pairs, one per 14 training episodes (the paper's observed rate).
query:
  k: 2
schedule:
  episodes_per_preference: 14.0
