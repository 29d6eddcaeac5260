# @package hydra.launcher
# Parallel runs on this machine in joblib worker processes (pip install -e '.[joblib]').
#   python -m pipelines.train -m +experiment=paper hydra/launcher=pbrl_joblib
# Extends the plugin's own config `joblib` (schema JobLibLauncherConf). This file cannot be named
# joblib.yaml: it would shadow the plugin's config of that name and `defaults: [joblib]` would
# then include itself.
#
# Threads: each run sets torch to `threads` (conf/train.yaml, 1). joblib's process backend (loky)
# starts its workers with OMP/OPENBLAS/MKL/..._NUM_THREADS = cores // n_jobs (1 with the default
# below) unless the variable is already set in the calling shell, so numpy's BLAS does not
# oversubscribe either.
# Workers are reused: one process runs several jobs in turn (pbrl keeps no module-level state
# between runs; tests/pipelines/test_sweeps.py checks it).
defaults:
  - joblib

n_jobs: -1   # concurrent runs; -1 = one per CPU core. E.g. hydra.launcher.n_jobs=4
prefer: processes
verbose: 0
