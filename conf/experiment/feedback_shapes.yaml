# @package _global_
# Richer feedback than pairs (issue 24; results/feedback_shapes/README.md): the return model on both
# tasks with each query shape of conf/shape/ at equal teacher effort, 8 seeds (the 80 runs of record):
#   pairs           binary pairs, 1 per 14 training episodes
#   pairs_x2        binary pairs, 1 per 7 (as many pairwise comparisons as the rankings imply)
#   rank4           rankings of 4, 1 per 42 (3 preference-equivalents each), Plackett-Luce likelihood
#   rank4_pairwise  the same rankings, learned as their 6 implied pairs
#   graded          graded pairs (teacher=graded), 1 per 14
# Every shape asks at a fixed rate (schedule=fixed_rate), so the effort is fixed in advance.
#
#   python -m pipelines.train -m +experiment=feedback_shapes hydra/launcher=pbrl_joblib
#   python -m analysis.report multirun/feedback_shapes -o reports/feedback_shapes
#
# Job folders: <sweep dir>/<task>/<shape>/seed<seed>.
defaults:
  - override /schedule: fixed_rate
hydra:
  sweep:
    dir: multirun/feedback_shapes
    subdir: ${task.name}/${hydra:runtime.choices.shape}/seed${seed}
  sweeper:
    params:
      task: copy_memory,pendulum_xy
      +shape: pairs,pairs_x2,rank4,rank4_pairwise,graded
      seed: range(8)
