"""`hydra/launcher=pbrl_ray hydra.launcher.ray.init.address=auto` against a real running cluster
(`ray start --head --num-cpus=2`, as the README says): the sweep's logs equal plain runs', and a
job whose worker is killed resumes, on the sweep's next run (max_retries=0) or at once by Ray's own
retry (the default). Every wait is bounded."""

from __future__ import annotations

import os
import secrets
import shutil
import signal
import socket
import subprocess
from pathlib import Path

import pytest
from cluster import JOB, Sweep, job_dir, plain_logs, same_as_plain, wait_for
from helpers import CONF
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf
from test_sweeps import _ray_missing

from pbrl.job.lock import lock_holder
from pipelines.config_store import register

pytestmark = pytest.mark.skipif(_ray_missing() is not None, reason=str(_ray_missing()))
START_S, SWEEP_S = 180, 900  # bounds: the head's start, one sweep on a busy 2-core machine


@pytest.mark.parametrize(
    "address,resolved,store", [(None, "local", 78_643_200), ("null", None, 78_643_200), ("auto", "auto", None)]
)
def test_a_running_cluster_gets_no_object_store_size(address, resolved, store):
    """hydra-ray-launcher sets object_store_memory when the key is absent, which Ray refuses when it
    connects to a running cluster: pbrl_ray.yaml keeps the plugin's size for a local instance only."""
    register()
    overrides = ["hydra/launcher=pbrl_ray"] + ([f"hydra.launcher.ray.init.address={address}"] if address else [])
    with initialize_config_dir(version_base="1.3", config_dir=str(CONF)):
        cfg = compose(config_name="train", overrides=overrides, return_hydra_config=True)
    init = OmegaConf.to_container(cfg.hydra.launcher.ray.init, resolve=True)
    assert init["address"] == resolved and init["object_store_memory"] == store  # default: local


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def ray_head(tmp_path_factory):
    """A Ray head node started as a user starts one, torn down with its process group at the end.
    Ray >= 2.5x wants an auth token for `ray start`; the sweep gets the same one (RAY_AUTH_TOKEN)."""
    ray = shutil.which("ray")
    assert ray, "the ray CLI is not on PATH although ray is installed"
    env = {"RAY_AUTH_TOKEN": secrets.token_hex(32)}
    out = tmp_path_factory.mktemp("ray") / "head.txt"
    with out.open("w") as f:
        head = subprocess.Popen(
            [
                ray,
                "start",
                "--head",
                "--num-cpus=2",
                f"--port={_free_port()}",
                "--include-dashboard=false",
                "--disable-usage-stats",
                "--block",
            ],
            stdout=f,
            stderr=subprocess.STDOUT,
            start_new_session=True,
            env={**os.environ, **env},
        )
    try:
        wait_for("ray start --head", lambda: "will now block" in out.read_text() or head.poll() is not None, START_S)
        assert head.poll() is None, out.read_text()
        yield env
    finally:
        head.send_signal(signal.SIGTERM)  # --block: it stops every process it started
        try:
            head.wait(timeout=60)
        except subprocess.TimeoutExpired:
            os.killpg(head.pid, signal.SIGKILL)
            head.wait(timeout=60)


@pytest.fixture(scope="module")
def plain(tmp_path_factory):
    return plain_logs(tmp_path_factory.mktemp("plain"), [0, 1])


def _args(sweep: Path, seeds: str, *extra: str) -> list[str]:
    return [
        *JOB,
        f"seed={seeds}",
        "hydra/launcher=pbrl_ray",
        "hydra.launcher.ray.init.address=auto",
        f"hydra.sweep.dir={sweep}",
        *extra,
    ]


def _kill_worker_after_a_checkpoint(sweep_proc: Sweep, job: Path) -> int:
    """SIGKILL the Ray worker running `job` once it has written a checkpoint; its pid."""
    wait_for("a checkpoint of the job", lambda: (job / "checkpoint.pt").exists() or not sweep_proc.running(), SWEEP_S)
    assert sweep_proc.running(), sweep_proc.text()[-3000:]
    holder = lock_holder(job)
    assert holder is not None, "the job's folder is not locked by a live process"
    assert "ray::" in Path(f"/proc/{holder.pid}/cmdline").read_bytes().decode(errors="replace"), (
        "the lock holder is not a Ray worker"
    )
    os.kill(holder.pid, signal.SIGKILL)
    return holder.pid


@pytest.mark.slow
def test_sweep_on_a_running_cluster_equals_plain_runs_and_a_killed_worker_resumes_on_the_next_run(
    ray_head, plain, tmp_path
):
    sweep = tmp_path / "sweep"
    args = _args(sweep, "0,1", "hydra.launcher.ray.remote.max_retries=0")
    first = Sweep(args, tmp_path / "first.txt", ray_head)
    try:
        _kill_worker_after_a_checkpoint(first, job_dir(sweep, 0))
        code = first.wait(SWEEP_S)
    finally:
        first.stop()
    text = first.text()
    assert code == 1 and "object_store_memory must not be provided" not in text, text[-3000:]
    errors = [line for line in text.splitlines() if line.startswith("error: ")]
    assert len(errors) == 1 and "WorkerCrashedError" in errors[0] and "Traceback" not in text, text[-3000:]
    second = Sweep(args, tmp_path / "second.txt", ray_head)
    try:
        assert second.wait(SWEEP_S) == 0, second.text()[-3000:]
    finally:
        second.stop()
    assert "resuming from the checkpoint" in second.text()
    same_as_plain(sweep, plain)


@pytest.mark.slow
def test_a_killed_worker_is_retried_by_ray_and_resumes_in_the_same_sweep(ray_head, plain, tmp_path):
    sweep = tmp_path / "sweep"
    only = Sweep(_args(sweep, "0"), tmp_path / "sweep.txt", ray_head)
    try:
        _kill_worker_after_a_checkpoint(only, job_dir(sweep, 0))
        assert only.wait(SWEEP_S) == 0, only.text()[-3000:]
    finally:
        only.stop()
    assert "resuming from the checkpoint" in only.text()
    same_as_plain(sweep, {0: plain[0]})
