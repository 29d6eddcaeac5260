# One experiment of the paper: python -m pipelines.train task=pendulum_xy condition=return_model seed=3
# The schema is pbrl.config.RunConfig (registered by pipelines/train.py as `run_config`):
# every key here and in the groups is type-checked against it, and unknown keys are errors.
defaults:
  - run_config
  - task: copy_memory
  - condition: return_model
  - teacher: oracle
  - query: uniform
  - schedule: early_stopping
  - override hydra/job_logging: pbrl  # train.log opened at its first record: a refused run leaves none
  - _self_

# seed, threads, budget.episodes, ...: the schema's defaults (docs/reference/config.md).

hydra:
  run:
    dir: runs/${pbrl.path_part:task.name}/${pbrl.path_part:condition.name}/seed${seed}/${now:%Y-%m-%d_%H-%M-%S}
  sweep:
    dir: multirun/${now:%Y-%m-%d_%H-%M-%S}
    subdir: ${pbrl.path_part:task.name}/${pbrl.path_part:condition.name}/seed${seed}
  job:
    chdir: false
  output_subdir: null  # pipelines/train.py writes .hydra/ itself, once the job directory's decision is made
