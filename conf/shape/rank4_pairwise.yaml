# @package _global_
# +experiment=feedback_shapes: the same rankings of 4, learned as their 6 implied pairs (Bradley-Terry).
query:
  k: 4
train:
  ranking_loss: pairwise
schedule:
  episodes_per_preference: 42.0
