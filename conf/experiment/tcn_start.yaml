# @package _global_
# The TCN's start (issue: initialisation and dropout, results/paper/README.md): the model
# conditions with the two alternatives to the defaults (model.init=normal_0.01, model.dropout=0,
# whose runs are the paper grid's own), one factor at a time:
#   cited_code init (what Bai et al.'s code effectively does), and dropout 0.2 (that code's default).
#
#   python -m pipelines.train -m +experiment=tcn_start hydra/launcher=pbrl_joblib                     # Copy Memory, 8 seeds
#   python -m pipelines.train -m +experiment=tcn_start task=pendulum_xy condition=return_model seed='range(4)'
#
# Job folders: <sweep dir>/<task>/<condition>/<variant>/seed<seed>.
hydra:
  sweep:
    dir: multirun/tcn_start
    subdir: ${pbrl.path_part:task.name}/${pbrl.path_part:condition.name}/init_${pbrl.path_part:model.init}-dropout_${model.dropout}/seed${seed}
  sweeper:
    params:
      task: copy_memory
      condition: return_model,reward_model
      model: "{init:cited_code,dropout:0.0},{init:normal_0.01,dropout:0.2}"
      seed: range(8)
