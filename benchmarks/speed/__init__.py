"""Speed of pbrl on this machine: a script that prints tables and writes them as JSON (never a test).

    python -m benchmarks.speed                     # everything, several minutes
    python -m benchmarks.speed --quick             # fewer generations and repeats, 2-3 minutes
    python -m benchmarks.speed --no-scaling --no-memory
    python -m benchmarks.speed --ensembles 1 3 5   # only the ensemble table (ensemble.py)

Results go to benchmarks/results/speed.json and speed.md (`--json`). What the numbers mean, all
measured in one call on this machine, one thread, the process pinned to one CPU (`--cpus`):

Targets (issue 14; `targets.py`), each with its measured value, its goal, and met or not:
- generation vs step loop: a whole Pendulum-xy generation through `pbrl.loop.run` (32 training +
  8 eval episodes, selection, the model's prediction and training where the condition has one,
  logging on: `timed_run(...)["ms_per_generation"]`, a run's wall time over its generations)
  against the step-loop generation: gymnasium.make("Pendulum-v1") under an ObservationWrapper that
  drops the velocity, 32 episodes one after another, one `env.step` and one small torch MLP forward
  per step (see "rollouts" below). The ratio step loop / pbrl; goals >= 100x (true return), >= 14x
  (return model, reward model);
- Copy Memory return model: the same run's seconds per 100k training episodes (wall time x 100k /
  training episodes of the run); goal <= 20 s;
- logging overhead (`logging_overhead`): wall time inside `RunLog`'s methods over the time outside
  them, in the return-model run (the overhead over a run that logs nothing); goal <= 5 %;
- memory flat: peak RSS growth between the two budgets of `peak_memory` (fresh processes); goal:
  <= 5 % of the smaller budget's peak (the preference buffer, 2 x T x C float32 per preference,
  is the one thing that grows);
- the model's share (`model_throughput`, a report, no goal): GFLOP/s of the TCN's training step
  (`ReturnModel.train_round`: a bootstrap minibatch of 16 pairs of the task's episodes, both sides
  in one forward, backward, Adam) and of its prediction (`ReturnModel.predict` on 40 episodes, no
  grad), the net's useful FLOPs counted by hand (`tcn_flops`: 2 per multiply-add of the
  convolutions, downsample and head, forward and backward; elementwise ops, Adam and weight norm
  not counted; the test checks it against torch's FlopCounterMode on the reference net,
  pbrl/models/tcn_reference.py), each beside what
  torch.matmul achieves on the same core for GEMMs of the same total FLOPs in the convolutions'
  im2col shape (M = episodes x T, K = channels x kernel size, N = channels) and for a large
  1024^3 GEMM, so the gap to the arithmetic limit shows.
The generation timings and the model's share are measured `--repeats` rounds and the fastest of
each kept, so a slow moment of the machine drops out; the step loop is measured once per round
(twice with --quick) and its fastest kept; both ratios divide by it. (An earlier version also
measured the commit before the speed work, 616c425, side by side in a worker process with that
commit's tree; its results stay in benchmarks/results/speed.{json,md}.)

How cost grows (`scaling.py`): the marginal ms per generation of the true-return
and return-model Pendulum-xy conditions against population size (P parents, P children: 2P
training episodes + 8 eval episodes per generation) and episode length T. It is the difference
of a 1-generation and a (1 + n)-generation run over n (`--scaling-generations`), so set-up,
warm-up and the final log and artifacts drop out; wall and CPU time (CPU time is what another
process's use of the core does not inflate). Episode length is patched in the benchmark only (`episode_length`: the task
registry's steps and the vector env's max_episode_steps; pbrl's Pendulum-xy has 200 steps). The
per training-episode-step cost (ms per generation / (2P x T)) lets one extrapolate.

The other tables (`runs.py`, `rollouts.py`, `memory.py`):
- every task x condition: one run of a few hundred generations through `pbrl.loop.run` (logging
  on, the real MCAP log), timed end to end: generations per second, and seconds per 100k training
  episodes extrapolated linearly from it (a run's cost per generation is flat: one generation's
  work does not grow with the generation number, apart from the preference buffer's sampling);
- MCAP bytes on disk per logged episode (training and eval episodes) of those runs;
- logging overhead of the return-model run, two ways: the wall time spent inside `RunLog`'s
  methods over the time outside them (timed in the run itself: immune to the machine's speed
  drifting between runs), and the difference to runs with `RunLog` replaced by a writer that does
  nothing (`NullRunLog`, patched into `pbrl.supervisor` here; pbrl itself is unchanged), on/off pairs
  interleaved, the fastest of each kept;
- rollouts: one generation's Pendulum-xy training rollouts (32 episodes x 200 steps, memory policy
  H 8, hidden 32-64) with `pbrl.evolution.rollout.rollout`, then right after it the step-loop baseline
  (`step_loop`), the same policies and reset seeds; the ratio of the medians;
- peak resident memory (ru_maxrss) of one run in a fresh subprocess, at two budgets, to show it is
  flat in the number of episodes.

Projected full grid: 2 tasks x 4 conditions x 8 seeds x 100k training episodes, from the runs
table's seconds per 100k, 64 runs spread over 2 cores with no slowdown from running two at once:
a PROJECTION, not a measurement (the grid itself is timed separately).

By default the process (and its subprocesses) is pinned to one CPU (`--cpus`), so "one core"
means one core. Wall-clock times count; CPU times are printed beside them, since on a shared
machine another process can take the core for a while (the JSON records the load average).

The package, by concern: `common.py` (paths, tasks, budgets), `runs.py` (timed runs, the
episode-length patch, logging overhead), `rollouts.py` (the step-loop baseline), `model.py` (the
TCN's FLOPs and GFLOP/s), `scaling.py`, `memory.py`, `targets.py` (the targets table and the
projected grid), `ensemble.py`, `report.py` (the markdown) and `cli.py` (`main`).
"""

from benchmarks.speed.cli import main, targets
from benchmarks.speed.common import CONDITIONS, EPISODES_PER_GENERATION, PER_100K, ROOT, TASKS
from benchmarks.speed.ensemble import ensemble_costs, ensemble_markdown
from benchmarks.speed.memory import child_run, peak_memory
from benchmarks.speed.model import matmul_gflops, model_throughput, tcn_flops
from benchmarks.speed.report import machine, markdown, scaling_markdown, targets_markdown
from benchmarks.speed.rollouts import STEP_LOOP, rollout_comparison, step_loop
from benchmarks.speed.runs import NullRunLog, compose, episode_length, logging_overhead, timed_run
from benchmarks.speed.scaling import SCALING_CONDITIONS, SCALING_POINTS, scaling
from benchmarks.speed.targets import (
    GOALS,
    MODEL_JOBS,
    TARGET_JOBS,
    fastest_model,
    measure_targets,
    projected_grid,
    target_rows,
)

__all__ = [
    "CONDITIONS",
    "EPISODES_PER_GENERATION",
    "GOALS",
    "MODEL_JOBS",
    "PER_100K",
    "ROOT",
    "SCALING_CONDITIONS",
    "SCALING_POINTS",
    "STEP_LOOP",
    "TARGET_JOBS",
    "TASKS",
    "NullRunLog",
    "child_run",
    "compose",
    "ensemble_costs",
    "ensemble_markdown",
    "episode_length",
    "fastest_model",
    "logging_overhead",
    "machine",
    "main",
    "markdown",
    "matmul_gflops",
    "measure_targets",
    "model_throughput",
    "peak_memory",
    "projected_grid",
    "rollout_comparison",
    "scaling",
    "scaling_markdown",
    "step_loop",
    "target_rows",
    "targets",
    "targets_markdown",
    "tcn_flops",
    "timed_run",
]
