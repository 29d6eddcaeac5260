# @package hydra.launcher
# Runs each job as its own process through submitit on this machine (pip install -e '.[submitit]'):
# the same code path as SLURM without a cluster, for trying the submitit launcher out.
#   python -m pipelines.train -m +experiment=quick hydra/launcher=pbrl_submitit_local
# Extends the plugin's config `submitit_local` (schema LocalQueueConf).
#
# submitit's local executor starts *every* job of a batch at once. On a small machine cap the
# batch with the sweeper: hydra.sweeper.max_batch_size=<cores> (pipelines.reproduce does so).
# Each job's stdout/stderr and pickles go to <sweep dir>/.submitit/<job id>/.
defaults:
  - submitit_local

timeout_min: 1440    # a job is killed after this; the longest run alone takes ~4 min, but
                     # without max_batch_size all jobs share the cores at once
cpus_per_task: 1     # informational for the local executor (it does not pin cores)
tasks_per_node: 1
nodes: 1
