"""The experiment grids and the launchers: real multiruns of `python -m pipelines.train -m`.

Each multirun is a subprocess with a tiny budget (64 episodes = 2 generations) in a tmp sweep dir.
"""

from __future__ import annotations

import itertools
import os
import re
import shutil
import subprocess
import sys
import tempfile
from concurrent.futures import ThreadPoolExecutor
from importlib.util import find_spec
from pathlib import Path

import pytest
from helpers import CONF, messages
from hydra import compose, initialize_config_dir
from hydra.core.override_parser.overrides_parser import OverridesParser
from hydra.errors import ConfigCompositionException
from omegaconf.errors import ConfigKeyError, ValidationError

from pipelines.config_store import register

ROOT = Path(__file__).resolve().parents[2]
TASKS = ["copy_memory", "pendulum_xy"]
CONDITIONS = ["return_model", "reward_model", "true_return", "no_memory"]
TINY = ["budget.episodes=64", "log.progress=false"]
BAD_CONFIG = (ConfigCompositionException, ValidationError, ConfigKeyError)


def installed(module: str) -> bool:
    try:
        return find_spec(module) is not None
    except ModuleNotFoundError:  # not even the hydra_plugins namespace is there
        return False


def train(*args: str, timeout: float = 120, env: dict[str, str] | None = None) -> subprocess.CompletedProcess:
    """`python -m pipelines.train <args>` from the repository root; fails the test on a non-zero exit."""
    cmd = [sys.executable, "-m", "pipelines.train", *args]
    out = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=timeout, env=env)
    assert out.returncode == 0, f"{' '.join(cmd)} exited {out.returncode}\n{out.stdout[-3000:]}\n{out.stderr[-3000:]}"
    return out


def job_dirs(sweep: Path) -> set[str]:
    return {str(p.parent.relative_to(sweep)) for p in sweep.rglob("log.mcap")}


def sweep_grid(overrides: list[str]) -> tuple[str, dict, list[tuple[str, ...]]]:
    """The experiment's sweep dir, its sweeper params and the jobs they expand to (without running)."""
    register()
    with initialize_config_dir(version_base="1.3", config_dir=str(CONF)):
        cfg = compose(config_name="train", overrides=overrides, return_hydra_config=True)
    params = dict(cfg.hydra.sweeper.params)
    parsed = OverridesParser.create().parse_overrides([f"{k}={v}" for k, v in params.items()])
    values = [[str(v) for v in o.sweep_iterator()] for o in parsed]
    return cfg.hydra.sweep.dir, params, list(itertools.product(*values))


def assert_same_log(a: Path, b: Path) -> None:
    """Same messages field by field and same metadata; messages() already leaves out the log times."""
    scan_a, log_a = messages(a)
    scan_b, log_b = messages(b)
    assert scan_a.complete and scan_b.complete
    assert scan_a.metadata == scan_b.metadata
    assert log_a.keys() == log_b.keys()
    for topic in log_a:
        assert log_a[topic] == log_b[topic], f"{a} and {b} differ on {topic}"


# --- the grids, composed ---------------------------------------------------------------


def test_paper_grid_is_64_runs_with_the_default_budget_in_a_fixed_dir():
    sweep_dir, params, jobs = sweep_grid(["+experiment=paper"])
    assert sweep_dir == "multirun/paper"  # no timestamp: the same command finds the same job dirs
    assert set(params) == {"task", "condition", "seed"}
    assert len(jobs) == 64
    assert set(jobs) == set(itertools.product(TASKS, CONDITIONS, [str(s) for s in range(8)]))
    register()
    with initialize_config_dir(version_base="1.3", config_dir=str(CONF)):
        assert compose(config_name="train", overrides=["+experiment=paper"]).budget.episodes == 100_000


def test_quick_grid_is_small():
    sweep_dir, _, jobs = sweep_grid(["+experiment=quick"])
    assert sweep_dir == "multirun/quick"
    assert set(jobs) == set(itertools.product(TASKS, CONDITIONS, ["0", "1"]))
    register()
    with initialize_config_dir(version_base="1.3", config_dir=str(CONF)):
        assert compose(config_name="train", overrides=["+experiment=quick"]).budget.episodes == 6400


@pytest.mark.slow
@pytest.mark.parametrize(
    "launcher,extra,target",
    [
        ("pbrl_joblib", "joblib", "hydra_plugins.hydra_joblib_launcher.joblib_launcher.JoblibLauncher"),
        ("pbrl_submitit_local", "submitit", "hydra_plugins.hydra_submitit_launcher.submitit_launcher.LocalLauncher"),
        ("pbrl_submitit_slurm", "submitit", "hydra_plugins.hydra_submitit_launcher.submitit_launcher.SlurmLauncher"),
        ("pbrl_ray", "ray", "hydra_plugins.hydra_ray_launcher.ray_launcher.RayLauncher"),
    ],
)
def test_launcher_configs_extend_the_plugin_schemas(launcher, extra, target):
    if not installed(target.rsplit(".", 2)[0]):
        pytest.skip(f"the {extra} launcher plugin is not installed (pip install -e '.[{extra}]')")
    register()
    with initialize_config_dir(version_base="1.3", config_dir=str(CONF)):
        cfg = compose(
            config_name="train", overrides=["+experiment=paper", f"hydra/launcher={launcher}"], return_hydra_config=True
        )
        assert cfg.hydra.launcher._target_ == target
        # the plugin's schema types the keys: a wrong type or an unknown key is an error
        bad = {"pbrl_joblib": "n_jobs=two", "pbrl_ray": "ray=3"}.get(launcher, "timeout_min=long")
        with pytest.raises(BAD_CONFIG):
            compose(
                config_name="train",
                overrides=[f"hydra/launcher={launcher}", f"hydra.launcher.{bad}"],
                return_hydra_config=True,
            )
        with pytest.raises(BAD_CONFIG):
            compose(
                config_name="train",
                overrides=[f"hydra/launcher={launcher}", "hydra.launcher.no_such_key=1"],
                return_hydra_config=True,
            )
    # the experiment sets no launcher key, so every launcher composes with it and basic stays the default
    with initialize_config_dir(version_base="1.3", config_dir=str(CONF)):
        cfg = compose(config_name="train", overrides=["+experiment=paper"], return_hydra_config=True)
        assert cfg.hydra.launcher._target_ == "hydra._internal.core_plugins.basic_launcher.BasicLauncher"


# --- joblib: command-line sweeps win, job dirs, no state leaking between jobs of one worker -----


@pytest.fixture(scope="module")
def joblib_sweep(tmp_path_factory) -> Path:
    sweep = tmp_path_factory.mktemp("joblib") / "sweep"
    train(
        "-m",
        "+experiment=paper",
        "condition=return_model",
        "seed=0,1",
        *TINY,
        "hydra/launcher=pbrl_joblib",
        "hydra.launcher.n_jobs=1",
        f"hydra.sweep.dir={sweep}",
        "hydra.job_logging.formatters.simple.format='pid=%(process)d %(message)s'",
    )
    return sweep


@pytest.mark.slow
def test_command_line_sweep_overrides_the_experiment_and_dirs_are_readable(joblib_sweep):
    # +experiment=paper sweeps 2 tasks x 4 conditions x 8 seeds; the command line's
    # condition=return_model and seed=0,1 replace those two entries, the experiment's task sweep
    # stays: 2 x 1 x 2 = 4 jobs, not 64
    assert job_dirs(joblib_sweep) == {f"{t}/return_model/seed{s}" for t in TASKS for s in (0, 1)}
    assert (joblib_sweep / "multirun.yaml").exists()


@pytest.mark.slow
def test_jobs_in_one_worker_process_log_as_if_run_alone(joblib_sweep, tmp_path):
    order = [("copy_memory", 0), ("copy_memory", 1), ("pendulum_xy", 0), ("pendulum_xy", 1)]  # Hydra's job order
    pids = set()
    for task, seed in order:
        text = (joblib_sweep / task / "return_model" / f"seed{seed}" / "train.log").read_text()
        pids |= set(re.findall(r"^pid=(\d+) ", text, flags=re.M))
    assert len(pids) == 1, f"expected one joblib worker for all 4 jobs, found pids {pids}"

    # a job that ran after another job of the same task, and one after a job of the other task,
    # each against a fresh process of its own
    def alone(job):
        task, seed = job
        out = tmp_path / f"{task}-{seed}"
        train(f"task={task}", "condition=return_model", f"seed={seed}", *TINY, f"hydra.run.dir={out}")
        return out

    jobs = [("copy_memory", 1), ("pendulum_xy", 0)]
    with ThreadPoolExecutor(max_workers=2) as pool:
        alone_dirs = list(pool.map(alone, jobs))
    for (task, seed), out in zip(jobs, alone_dirs):
        assert_same_log(joblib_sweep / task / "return_model" / f"seed{seed}" / "log.mcap", out / "log.mcap")


# --- submitit_local and ray ------------------------------------------------------------------


@pytest.mark.skipif(not installed("hydra_plugins.hydra_submitit_launcher"), reason="pip install -e '.[submitit]'")
@pytest.mark.slow
def test_submitit_local_multirun(tmp_path, joblib_sweep):
    sweep = tmp_path / "sweep"
    train(
        "-m",
        "task=pendulum_xy",
        "condition=return_model",
        "seed=0",
        *TINY,
        "hydra/launcher=pbrl_submitit_local",
        f"hydra.sweep.dir={sweep}",
    )
    assert job_dirs(sweep) == {"pendulum_xy/return_model/seed0"}
    assert list((sweep / ".submitit").glob("*/*_log.out"))  # the job ran through submitit
    job = "pendulum_xy/return_model/seed0/log.mcap"
    assert_same_log(sweep / job, joblib_sweep / job)  # the same log as in a joblib worker


def _ray_missing() -> str | None:
    if not installed("ray") or not installed("hydra_plugins.hydra_ray_launcher"):
        return (
            "hydra-ray-launcher is not installed: it is an optional extra (pip install -e '.[ray]', about "
            "50 s and 60 packages in a fresh venv), so CI runs this test only where the extra is installed"
        )
    import cloudpickle

    if int(cloudpickle.__version__.split(".")[0]) >= 3:
        return f"hydra-ray-launcher 1.2.2 needs cloudpickle<3, found {cloudpickle.__version__}"
    return None


@pytest.mark.skipif(_ray_missing() is not None, reason=str(_ray_missing()))
@pytest.mark.slow
def test_ray_multirun_on_a_local_instance(tmp_path, joblib_sweep):
    """A private Ray instance even where an earlier cluster on this machine left its address behind
    (<ray temp dir>/ray_current_cluster): ray.init(address=None) would try to join that dead cluster."""
    sweep = tmp_path / "sweep"
    ray_tmp = Path(tempfile.mkdtemp(prefix="ray", dir="/tmp"))  # short: Ray's socket paths live under it
    (ray_tmp / "ray").mkdir()
    (ray_tmp / "ray" / "ray_current_cluster").write_text("127.0.0.1:1")  # a cluster long gone
    try:
        train(
            "-m",
            "task=pendulum_xy",
            "condition=return_model",
            "seed=0",
            *TINY,
            "hydra/launcher=pbrl_ray",
            f"hydra.sweep.dir={sweep}",
            timeout=240,
            env={**os.environ, "RAY_TMPDIR": str(ray_tmp)},
        )
    finally:
        shutil.rmtree(ray_tmp, ignore_errors=True)
    assert job_dirs(sweep) == {"pendulum_xy/return_model/seed0"}
    job = "pendulum_xy/return_model/seed0/log.mcap"
    assert_same_log(sweep / job, joblib_sweep / job)


@pytest.mark.slow
def test_joblib_workers_get_single_threaded_blas():
    """With n_jobs = cores (pbrl_joblib's -1), loky starts each worker with the BLAS/OpenMP thread
    variables at cores // n_jobs = 1, so numpy does not oversubscribe (torch: threads: 1)."""
    names = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")
    env = {k: v for k, v in os.environ.items() if k not in names}
    code = (
        "import os; from joblib import Parallel, delayed; "
        f"print(Parallel(n_jobs=-1)(delayed(lambda: [os.environ.get(k) for k in {names!r}])() for _ in range(2)))"
    )
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == str([["1"] * 3] * 2), out.stdout


@pytest.mark.skipif(not installed("hydra_plugins.hydra_submitit_launcher"), reason="pip install -e '.[submitit]'")
def test_submitit_slurm_config_makes_a_valid_sbatch_script(tmp_path, monkeypatch):
    """No cluster here: build the sbatch file submitit would submit, the way the launcher passes the
    config (hydra_submitit_launcher.SlurmLauncher.launch), with a stand-in srun on PATH."""
    import submitit
    from hydra_plugins.hydra_submitit_launcher.config import BaseQueueConf
    from omegaconf import OmegaConf

    (tmp_path / "srun").write_text("#!/bin/sh\nexit 0\n")
    (tmp_path / "srun").chmod(0o755)
    monkeypatch.setenv("PATH", f"{tmp_path}{os.pathsep}{os.environ['PATH']}")
    register()
    with initialize_config_dir(version_base="1.3", config_dir=str(CONF)):
        cfg = compose(
            config_name="train",
            return_hydra_config=True,
            overrides=["+experiment=paper", "hydra/launcher=pbrl_submitit_slurm", "hydra.launcher.partition=cpu"],
        )
    params = OmegaConf.to_container(cfg.hydra.launcher, resolve=False)
    for key in ("_target_", "submitit_folder"):
        params.pop(key)
    executor = submitit.AutoExecutor(
        folder=tmp_path / "submitit", cluster="slurm", slurm_max_num_timeout=params.pop("max_num_timeout")
    )
    base = set(OmegaConf.structured(BaseQueueConf).keys())
    executor.update_parameters(**{k if k in base else f"slurm_{k}": v for k, v in params.items() if k != "name"})
    script = executor._executor._make_submission_file_text("python -m submitit.core._submit x", "uid")
    for line in (
        "--partition=cpu",
        "--cpus-per-task=1",
        f"--time={params['timeout_min']}",
        "--mem=2GB",
        "export OMP_NUM_THREADS=1",
    ):
        assert line in script, script
    assert "--account" not in script and "--qos" not in script  # placeholders left null are not passed
