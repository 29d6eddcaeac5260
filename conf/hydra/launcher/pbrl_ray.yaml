# @package hydra.launcher
# Runs the jobs as Ray tasks (pip install -e '.[ray]': hydra-ray-launcher 1.2.2, cloudpickle<3).
#   python -m pipelines.train -m +experiment=quick hydra/launcher=pbrl_ray
# Extends the plugin's config `ray` (schema RayLauncherConf). By default it starts a private
# local Ray instance on this machine (address local) and stops it when the sweep ends; to use a
# running cluster instead: hydra.launcher.ray.init.address=auto (or ray://<head>:10001).
# Not null: ray.init(address=None) first tries RAY_ADDRESS and then the last cluster started on
# this machine (<ray temp dir>/ray_current_cluster), which may be long dead, and it refuses the
# launcher's object_store_memory when it connects; "local" always starts a fresh instance.
# Each job is a Ray task with num_cpus 1, so Ray runs at most one job per CPU; Ray also starts
# each worker with OMP_NUM_THREADS set to the task's num_cpus, so BLAS stays single-threaded.
defaults:
  - ray

ray:
  init:
    address: local         # local = start a private Ray instance; auto = connect to a running one
    include_dashboard: false
  remote:
    num_cpus: 1            # one core per run (threads: 1 in conf/train.yaml)
    max_calls: 1           # a fresh worker process per job
