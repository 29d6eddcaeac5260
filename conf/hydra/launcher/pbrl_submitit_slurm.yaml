# @package hydra.launcher
# One SLURM array job per sweep (pip install -e '.[submitit]'), submitted from a login node:
#   python -m pipelines.train -m +experiment=paper hydra/launcher=pbrl_submitit_slurm \
#       hydra.launcher.partition=cpu hydra.launcher.account=myproject
# Extends the plugin's config `submitit_slurm` (schema SlurmQueueConf); every key of that schema
# can be overridden as hydra.launcher.<key>=... . The values below are placeholders: set the
# partition (and account/qos where your cluster needs them) for your site.
# The submitting command waits for the array to finish; keep it in tmux/screen or submit the
# command itself as a small job. Logs: <sweep dir>/.submitit/<array id>_<task>/.
defaults:
  - submitit_slurm

partition: null       # e.g. cpu, short; null = the cluster's default partition
account: null         # e.g. my_project, where the cluster charges accounts
qos: null
timeout_min: 60       # wall-clock limit per run (sbatch --time), minutes; the longest run
                      # (Pendulum-xy, return model, 100k episodes) took 3.6 min on one core here
cpus_per_task: 1      # each run is single-threaded (threads: 1 in conf/train.yaml)
mem_gb: 2             # per run (sbatch --mem); measured peak 0.43 GB for the largest run
tasks_per_node: 1
nodes: 1
array_parallelism: 64 # runs of the array allowed at once (the full grid is 64 runs)
max_num_timeout: 0    # no automatic resubmission; re-run the same command to resume instead
setup:                # shell lines run in the job before python starts: keep BLAS single-threaded
  - export OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 MKL_NUM_THREADS=1
# Signals (README "On a cluster"): submitit runs each task through srun, and srun answers a SIGTERM
# of its own (pre-emption's default signal goes to the whole job, as `scancel --signal=TERM --full`
# does) by killing the task: the run then resumes from its last checkpoint (`checkpoint.every`) when
# the command is run again. A SIGTERM to the task alone (`scancel --signal=TERM <job>`) stops it
# cleanly, and so does SIGUSR2 (submitit's signal, `signal_delay_s` before the time limit), which
# pbrl_submitit_slurm_requeue.yaml turns into a requeue.
