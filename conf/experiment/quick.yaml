# @package _global_
# The paper's grid, shrunk to run end to end in minutes on a laptop: both tasks x the four
# conditions x 2 seeds = 16 runs of 6400 training episodes (200 generations) each.
#
#   python -m pipelines.train -m +experiment=quick hydra/launcher=pbrl_joblib
#
# Not a reproduction of the paper's numbers: it checks that the whole pipeline (grid, launcher,
# logs, analysis report) works. Command-line overrides apply as for experiment=paper.
defaults:
  - paper
  - _self_

budget:
  episodes: 6400

hydra:
  sweep:
    dir: multirun/quick
  sweeper:
    params:
      seed: range(2)
