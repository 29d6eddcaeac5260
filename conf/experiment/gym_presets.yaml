# @package _global_
# The gymnasium presets of conf/task/ (docs/gym.md): each preset x the
# return model and the true return x 4 seeds = 40 short runs of 1600 training episodes (50 generations).
#
#   python -m pipelines.train -m +experiment=gym_presets hydra/launcher=pbrl_joblib
#   python -m analysis.report multirun/gym_presets -o reports/gym_presets
#
# Needs the optional tasks' packages: pip install -e '.[popgym,box2d]'.
budget:
  episodes: 1600

hydra:
  sweep:
    dir: multirun/gym_presets
  sweeper:
    params:
      task: cartpole_positions,mountaincar_position,lunarlander_no_velocity,popgym_repeat_previous,popgym_stateless_cartpole
      condition: return_model,true_return
      seed: range(4)
