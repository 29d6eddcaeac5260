"""`hydra/launcher=pbrl_submitit_slurm` on a real one-node SLURM cluster (.ci/slurm-up.sh, which
.ci/run calls; without one the tests skip, saying why): a sweep's logs equal plain runs'; array
tasks pre-empted with SIGTERM resume to the same logs when the sweep is run again; with
pbrl_submitit_slurm_requeue a SIGUSR2 (submitit's signal) requeues the task, which resumes in the
same sweep; and examples/slurm_preemptible.sbatch stops, requeues itself and resumes.

The cluster has no accounting (no slurmdbd), so submitit cannot see the state of a task that ended
without writing its result: a sweep whose task was stopped waits until it is itself stopped. Every
wait here is bounded."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest
from cluster import JOB, ROOT, Sweep, end_status, job_dir, plain_logs, same_as_plain, wait_for
from helpers import messages
from test_sweeps import installed

SWEEP_S, STOP_S = 900, 180  # bounds: a sweep on a busy 2-core machine; a task's stop after its signal


def _slurm_missing() -> str | None:
    if os.environ.get("PBRL_SLURM_UNAVAILABLE"):
        return f"the one-node SLURM cluster did not start (.ci/slurm-up.sh): {os.environ['PBRL_SLURM_UNAVAILABLE']}"
    if not installed("hydra_plugins.hydra_submitit_launcher"):
        return "the submitit launcher is not installed (pip install -e '.[submitit]')"
    if shutil.which("sinfo") is None:
        return "no SLURM on this machine (sinfo not found): .ci/slurm-up.sh starts a one-node cluster (as root)"
    out = subprocess.run(["sinfo", "-h", "-o", "%T"], capture_output=True, text=True, timeout=60)
    if out.returncode or not {"idle", "mixed", "allocated"} & set(out.stdout.split()):
        return f"no SLURM node is up: sinfo says {(out.stdout + out.stderr).strip() or 'nothing'}"
    return None


MISSING = _slurm_missing()
pytestmark = [pytest.mark.slow, pytest.mark.skipif(MISSING is not None, reason=str(MISSING))]


def _slurm(*args: str) -> str:
    out = subprocess.run(list(args), capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, f"{' '.join(args)}: {out.stderr}"
    return out.stdout


def _queued(job: str) -> str:
    """The job's state while SLURM still runs or holds it (PENDING, RUNNING, ...); "" once it has left.
    squeue fails for a job SLURM no longer knows ("Invalid job id"), and also when slurmctld is too
    busy to answer (a loaded machine): only the first means the job has left."""
    for _ in range(10):
        out = subprocess.run(["squeue", "-h", "-o", "%T", "-j", job], capture_output=True, text=True, timeout=60)
        if out.returncode == 0:
            return out.stdout.strip()
        if "Invalid job id" in out.stderr:
            return ""
        time.sleep(1)
    return "UNKNOWN"  # squeue kept failing: not known to have left


def _array_tasks(sweep: Path) -> dict[int, str]:
    """Array task index -> SLURM id (`<array>_<index>`): submitit's folders under <sweep>/.submitit/.
    A sweep of one job is submitted as a plain job (submitit does not make an array of one): index 0."""
    names = [p.name for p in (sweep / ".submitit").glob("*")]
    tasks = {int(m[2]): m[0] for name in names if (m := re.fullmatch(r"(\d+)_(\d+)", name))}
    plain = [name for name in names if name.isdigit()]
    return tasks or ({0: plain[0]} if len(plain) == 1 else {})


def _task_logs(sweep: Path) -> str:
    """What the sweep's tasks printed (submitit's <sweep>/.submitit/<task>/*_log.out and .err)."""
    return "".join(p.read_text(errors="replace") for p in sorted((sweep / ".submitit").glob("*/*_log.*")))


def _start_soon(job: str) -> None:
    """Start a requeued job in a few seconds, not SLURM's ~2 min hold. Not `StartTime=now`: a start in
    the second of the requeue finds the job's old credential revoked at that same second, and slurmctld
    ends the job ("Killing non-startable batch JobId=...: Job credential revoked"), exit 1."""
    _slurm("scontrol", "update", f"jobid={job}", "StartTime=now+5")


def _ctld_lines(job: str) -> str:
    """slurmctld's log lines about one job (where .ci/slurm-up.sh writes it), for a failure's message."""
    log = Path("/var/log/slurm/slurmctld.log")
    lines = log.read_text(errors="replace").splitlines() if log.exists() else []
    return "\n".join(line for line in lines if re.search(rf"JobId={job}\b", line))[-3000:] or "(none)"


def _accounting() -> bool:
    return subprocess.run(["sacct", "-n", "-X", "-S", "now"], capture_output=True, timeout=60).returncode == 0


@pytest.fixture(scope="module")
def plain(tmp_path_factory):
    return plain_logs(tmp_path_factory.mktemp("plain"), [0, 1])


def _args(sweep: Path, seeds: str, launcher: str = "pbrl_submitit_slurm") -> list[str]:
    return [*JOB, f"seed={seeds}", f"hydra/launcher={launcher}", f"hydra.sweep.dir={sweep}"]


def _running_with_a_checkpoint(sweep_proc: Sweep, sweep: Path, seeds: list[int]) -> dict[int, str]:
    """Wait until each seed's task has written a checkpoint (it runs, and can resume); the task ids."""
    for seed in seeds:
        wait_for(
            f"a checkpoint of seed {seed}",
            lambda: (job_dir(sweep, seed) / "checkpoint.pt").exists() or not sweep_proc.running(),
            SWEEP_S,
        )
        assert sweep_proc.running(), sweep_proc.text()[-3000:]
    tasks = _array_tasks(sweep)
    assert set(tasks) >= set(range(len(seeds))), tasks
    return tasks


def test_a_sweep_equals_plain_runs_and_tasks_preempted_with_sigterm_resume_on_its_next_run(plain, tmp_path):
    sweep = tmp_path / "sweep"
    first = Sweep(_args(sweep, "0,1"), tmp_path / "first.txt")
    try:
        tasks = _running_with_a_checkpoint(first, sweep, [0, 1])  # Hydra's job order: task 0 is seed 0
        _slurm("scancel", "--signal=TERM", tasks[0])  # to the task alone: the run stops at once, cleanly
        _slurm("scancel", "--signal=TERM", "--full", tasks[1])  # to the whole job, as pre-emption: srun kills the task
        for task in tasks.values():
            wait_for(f"task {task} to leave the queue", lambda: not _queued(task), STOP_S)
        assert end_status(job_dir(sweep, 0)) == ("interrupted", "SIGTERM")
        assert end_status(job_dir(sweep, 1))[0] != "complete"
        if not _accounting():  # submitit cannot tell the tasks ended: the sweep waits until stopped
            assert first.running()
    finally:
        first.stop()
    second = Sweep(_args(sweep, "0,1"), tmp_path / "second.txt")
    try:
        assert second.wait(SWEEP_S) == 0, second.text()[-3000:]
    finally:
        second.stop()
    assert _task_logs(sweep).count("resuming from the checkpoint") == 2
    same_as_plain(sweep, plain)


def test_the_requeue_launcher_resumes_a_task_signalled_usr2_in_the_same_sweep(plain, tmp_path):
    sweep = tmp_path / "sweep"
    only = Sweep(_args(sweep, "0", "pbrl_submitit_slurm_requeue"), tmp_path / "sweep.txt")
    try:
        task = _running_with_a_checkpoint(only, sweep, [0])[0]
        _slurm("scancel", "--signal=USR2", task)
        wait_for(
            "the stop of the signalled run", lambda: end_status(job_dir(sweep, 0)) == ("interrupted", "SIGUSR2"), STOP_S
        )
        wait_for("the requeue", lambda: _queued(task) == "PENDING" or not only.running(), STOP_S)
        _start_soon(task)
        assert only.wait(SWEEP_S) == 0, only.text()[-3000:]
    finally:
        only.stop()
    logs = _task_logs(sweep)
    assert "Requeued job" in logs and "resuming from the checkpoint" in logs
    same_as_plain(sweep, {0: plain[0]})


def test_the_sbatch_recipe_stops_on_its_signal_requeues_itself_and_resumes(plain, tmp_path):
    """examples/slurm_preemptible.sbatch: SIGTERM to the batch script (what --signal=B:TERM@120 sends
    before the time limit) -> the run checkpoints and exits 143 -> the script requeues the job -> the
    job's next start resumes the run to the plain run's log."""
    job = tmp_path / "run"
    env = {
        **os.environ,
        "PATH": f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}",
        "PYTHONPATH": str(ROOT),
    }
    submitted = subprocess.run(
        [
            "sbatch",
            "--parsable",
            f"--chdir={ROOT}",
            f"--output={tmp_path}/slurm-%j.out",
            str(ROOT / "examples" / "slurm_preemptible.sbatch"),
            str(job),
            *JOB,
            "seed=0",
        ],
        capture_output=True,
        text=True,
        timeout=60,
        env=env,
    )
    assert submitted.returncode == 0, submitted.stderr
    slurm_job = submitted.stdout.strip().split(";")[0]
    try:
        wait_for("a checkpoint of the run", lambda: (job / "checkpoint.pt").exists() or not _queued(slurm_job), SWEEP_S)
        _slurm("scancel", "--signal=TERM", "--batch", slurm_job)
        wait_for(
            "the stop and the requeue",
            lambda: end_status(job) == ("interrupted", "SIGTERM") and _queued(slurm_job) == "PENDING",
            STOP_S,
        )
        _start_soon(slurm_job)
        wait_for("the requeued job to end", lambda: not _queued(slurm_job), SWEEP_S, poll=2)
    finally:
        if _queued(slurm_job):
            subprocess.run(["scancel", slurm_job], timeout=60)
    output = (tmp_path / f"slurm-{slurm_job}.out").read_text()
    why = f"{output[-3000:]}\nslurmctld on the job:\n{_ctld_lines(slurm_job)}"
    assert "resuming from the checkpoint" in output, why
    assert end_status(job) == ("complete", ""), why
    assert messages(job / "log.mcap")[1] == plain[0]
