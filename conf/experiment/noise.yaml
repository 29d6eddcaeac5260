# @package _global_
# Inaccurate teachers (issue 9; results/noise/README.md): the return model (the
# default condition) with each teacher preset x 4 seeds, one task per command (the budgets differ):
#
#   python -m pipelines.train -m +experiment=noise task=copy_memory budget.episodes=12800 hydra/launcher=pbrl_joblib
#   python -m pipelines.train -m +experiment=noise task=pendulum_xy budget.episodes=2400 hydra/launcher=pbrl_joblib
#
# and the comparison the question asks for, the reward model with the perfect teacher at the same budgets:
#
#   python -m pipelines.train -m +experiment=noise task=copy_memory budget.episodes=12800 condition=reward_model teacher=oracle hydra/launcher=pbrl_joblib
#   python -m pipelines.train -m +experiment=noise task=pendulum_xy budget.episodes=2400 condition=reward_model teacher=oracle hydra/launcher=pbrl_joblib
#
# Job folders: <sweep dir>/<task>/<condition>/<teacher>_mistake<eps>/seed<seed>.
# `python -m analysis.report <sweep dir>` draws the final mean-of-best-8 against the teacher.
hydra:
  sweep:
    dir: multirun/noise
    subdir: ${pbrl.path_part:task.name}/${pbrl.path_part:condition.name}/${pbrl.path_part:teacher.name}_mistake${teacher.eps_mistake}/seed${seed}
  sweeper:
    params:
      teacher: oracle,mistake,mistake25,stochastic,myopic,equal
      seed: range(4)
