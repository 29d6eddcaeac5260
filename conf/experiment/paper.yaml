# @package _global_
# The paper's grid (section 4): both tasks x the four conditions of section 4.2 x 8 seeds
# = 64 runs, each with the default budget (budget.episodes in conf/train.yaml).
#
#   python -m pipelines.train -m +experiment=paper hydra/launcher=pbrl_joblib
#
# Command-line sweeps replace the entry of the same key here, so the grid narrows or resizes
# without editing this file:
#   python -m pipelines.train -m +experiment=paper seed=0,1 task=pendulum_xy budget.episodes=6400
# The sweep folder is fixed (no timestamp): running the same command again finds the same job
# folders, skips the runs whose log is complete and re-runs the others (resume). Each job folder
# is <sweep dir>/<task>/<condition>/seed<seed> (hydra.sweep.subdir in conf/train.yaml).
hydra:
  sweep:
    dir: multirun/paper
  sweeper:
    params:
      task: copy_memory,pendulum_xy
      condition: return_model,reward_model,true_return,no_memory
      seed: range(8)
