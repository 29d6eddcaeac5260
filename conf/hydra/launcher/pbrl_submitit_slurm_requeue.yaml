# @package hydra.launcher
# pbrl_submitit_slurm with submitit's requeue: the sweep keeps going through pre-emptions and time
# limits by itself, no second run of the command needed (pip install -e '.[submitit]').
#   python -m pipelines.train -m +experiment=paper hydra/launcher=pbrl_submitit_slurm_requeue \
#       hydra.launcher.partition=cpu
# SLURM sends SIGUSR2 `signal_delay_s` before a task's time limit (sbatch --signal=USR2@120), and
# at pre-emption where the site sets PreemptParameters=send_user_signal; `scancel --signal=USR2`
# does the same by hand. pbrl stops within a generation, writes its checkpoint and closes its log
# (`interrupted`, reason SIGUSR2), then hands the signal to submitit, which requeues the array task
# (`scontrol requeue`). When SLURM starts it again, the run resumes from its checkpoint to the log
# of an uninterrupted run (tests/pipelines/test_slurm_cluster.py). A plain SIGTERM (the default
# pre-emption signal, scancel) is not requeued by submitit: run the same command again to resume.
defaults:
  - pbrl_submitit_slurm

max_num_timeout: 3    # requeues after a time limit (pre-emptions are requeued without a limit)
signal_delay_s: 120   # SIGUSR2 this long before the time limit: enough for pbrl's stop (README "On a cluster")
