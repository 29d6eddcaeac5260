# @package _global_
# The model's input and the TCN's start (issue 19): Copy Memory's model conditions over
# {model.input: paper, obs_action} x {model.init: normal_0.01, cited_code} x 16 seeds, and
# Pendulum-xy's return model over both inits with the paper input, 8 seeds, full budget.
#
#   python -m pipelines.train -m +experiment=input_init hydra/launcher=pbrl_joblib
#   python -m pipelines.train -m +experiment=input_init task=pendulum_xy condition=return_model model.input=paper 'seed=range(8)' hydra/launcher=pbrl_joblib
#
# Job folders: <sweep dir>/<task>/<condition>/input_<input>-init_<init>/seed<seed>; results/paper/README.md
# has what came out (python -m analysis.variants ... --keys model.input,model.init).
hydra:
  sweep:
    dir: multirun/input_init
    subdir: ${task.name}/${condition.name}/input_${model.input}-init_${model.init}/seed${seed}
  sweeper:
    params:
      task: copy_memory
      condition: return_model,reward_model
      model.input: paper,obs_action
      model.init: normal_0.01,cited_code
      seed: range(16)
