"""What the report command costs at import: `python -X importtime` lists every module it imports,
and neither torch nor numba is among them (they cost seconds; the analysis needs neither)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def _imported(code: str) -> set[str]:
    """The modules `python -X importtime -c code` imports (its stderr has one line per module)."""
    done = subprocess.run(
        [sys.executable, "-X", "importtime", "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=120
    )
    assert done.returncode == 0, done.stderr[-2000:]
    lines = [line for line in done.stderr.splitlines() if line.startswith("import time:") and "|" in line]
    return {line.rsplit("|", 1)[1].strip() for line in lines}


def _tops(names: set[str]) -> set[str]:
    return {n.split(".")[0] for n in names}


@pytest.mark.parametrize("module", ["analysis.report.command", "analysis.report", "pbrl"])
def test_no_torch_and_no_numba_at_import(module):
    names = _imported(f"import {module}")
    assert module in names  # the listing is of this import
    tops = _tops(names)
    assert not tops & {"torch", "numba"}, sorted(tops & {"torch", "numba"})


def test_import_pbrl_still_registers_the_tasks_and_gives_the_loaders():
    code = (
        "import sys, gymnasium, pbrl; "
        "assert 'pbrl/CopyMemory-v0' in gymnasium.registry and 'pbrl/PendulumXY-v0' in gymnasium.registry; "
        "from pbrl.job import artifacts; "
        "assert pbrl.load_policy is artifacts.load_policy and pbrl.load_model is artifacts.load_model; "
        "from pbrl.tasks import CopyMemoryEnv, PendulumXYVecEnv; "
        "assert pbrl.envs.CopyMemoryEnv is CopyMemoryEnv; "
        "print('numba' in sys.modules)"
    )
    done = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr[-2000:]
    assert done.stdout.strip() == "True"  # the env classes, asked for, are the real ones (they need numba)


def test_an_unknown_name_is_still_an_attribute_error():
    import pbrl
    import pbrl.tasks

    with pytest.raises(AttributeError, match="no attribute 'nothing'"):
        pbrl.nothing  # noqa: B018
    with pytest.raises(AttributeError, match="no attribute 'nothing'"):
        pbrl.tasks.nothing  # noqa: B018
