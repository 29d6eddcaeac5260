# @package _global_
# +experiment=feedback_shapes: pairs with a grade (teacher=graded's thresholds), one per 14 training episodes.
query:
  k: 2
teacher:
  name: graded
  grades: [0.1, 0.5, 1.5]
schedule:
  episodes_per_preference: 14.0
