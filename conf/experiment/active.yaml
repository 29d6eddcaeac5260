# @package _global_
# Query selection and query budgets (issue 9; results/active/README.md): the
# return model as an ensemble of K = 3 (for every query method, so that only the choice of pairs
# differs) x {uniform, disagreement, entropy} x {early_stopping, fixed_rate 1/14, fixed_rate 1/28}
# x 4 seeds, one task per command (the budgets differ):
#
#   python -m pipelines.train -m +experiment=active task=copy_memory budget.episodes=9600 hydra/launcher=pbrl_joblib
#   python -m pipelines.train -m +experiment=active task=pendulum_xy budget.episodes=1600 hydra/launcher=pbrl_joblib
#
# Job folders: <sweep dir>/<task>/<query>/<schedule>_<episodes per preference>/seed<seed>
# (early_stopping ignores the rate). `python -m analysis.report <sweep dir>` draws learning
# curves against preferences asked.
model:
  ensemble: 3
hydra:
  sweep:
    dir: multirun/active
    subdir: ${pbrl.path_part:task.name}/${pbrl.path_part:query.name}/${pbrl.path_part:schedule.name}_${schedule.episodes_per_preference}/seed${seed}
  sweeper:
    params:
      query: uniform,disagreement,entropy
      schedule: early_stopping,fixed_rate,fixed_rate_half
      seed: range(4)
