#!/bin/bash
# One pbrl run as a SLURM batch job that survives pre-emption and its time limit (README "On a cluster"):
#   sbatch examples/slurm_preemptible.sbatch runs/pxy3 task=pendulum_xy seed=3
# SLURM sends SIGTERM to this script 120 s before the time limit (--signal=B:TERM@120), or at
# pre-emption. The script passes it on to the run, which stops within a generation, writes its
# checkpoint and closes its log (status interrupted, exit code 143); the script then requeues the
# job, and when SLURM starts it again, the same command resumes from the checkpoint to the log of
# an uninterrupted run. Any other ending is final. Without --requeue (or where the site forbids it),
# submit the same command again instead: it resumes the same way.
#SBATCH --job-name=pbrl
#SBATCH --cpus-per-task=1
#SBATCH --mem=2G
#SBATCH --time=60
#SBATCH --signal=B:TERM@120
#SBATCH --requeue
#SBATCH --open-mode=append
#SBATCH --output=pbrl-%j.out
set -u
dir=$1
shift
export OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 MKL_NUM_THREADS=1
python -m pipelines.train "$@" "hydra.run.dir=$dir" log.progress=false &
run=$!
trap 'kill -TERM "$run" 2>/dev/null' TERM
wait "$run"
code=$?
while [ "$code" -gt 128 ] && kill -0 "$run" 2>/dev/null; do  # the trap ended the wait: wait for the stop
  wait "$run"
  code=$?
done
if [ "$code" -eq 143 ]; then
  scontrol requeue "$SLURM_JOB_ID"  # stopped by SIGTERM: run again later, and resume
fi
exit "$code"
