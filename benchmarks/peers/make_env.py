"""Make the peer venv, benchmarks/peers/.venv, from requirements.txt (imitation 1.0.1 on gymnasium 0.29).

    python benchmarks/peers/make_env.py            # any Python >= 3.10; about 90 s on the 2-core machine
    python benchmarks/peers/make_env.py --force    # remove an existing .venv first

Nothing of pbrl is installed there: pbrl is on gymnasium 1.4, the peer on 0.29. The tasks and the teacher
the peer runs are standalone files beside this one (peer_envs.py, peer_teacher.py). At the end the new venv's
versions are printed and checked against the pins, and pbrl is checked to be absent.
"""

from __future__ import annotations

import argparse
import json
import re
import shutil
import subprocess
import sys
import venv
from pathlib import Path

HERE = Path(__file__).resolve().parent
VENV = HERE / ".venv"
REQUIREMENTS = HERE / "requirements.txt"

CHECK = """
import importlib.metadata as md, importlib.util, json
names = ["torch", "imitation", "sb3-contrib", "stable-baselines3", "gymnasium", "numpy"]
print(json.dumps({"versions": {n: md.version(n) for n in names},
                  "pbrl_importable": importlib.util.find_spec("pbrl") is not None}))
"""


def pins() -> dict[str, str]:
    out = {}
    for line in REQUIREMENTS.read_text().splitlines():
        m = re.match(r"\s*([A-Za-z0-9_.-]+)==([^\s#]+)", line)
        if m:
            out[m.group(1)] = m.group(2)
    return out


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--force", action="store_true", help="remove an existing venv first")
    p.add_argument("--venv", type=Path, default=VENV, help=f"where (default {VENV})")
    args = p.parse_args(argv)
    if args.venv.exists():
        if not args.force:
            raise SystemExit(f"{args.venv} exists: use it, or --force to make it anew")
        shutil.rmtree(args.venv)
    venv.EnvBuilder(with_pip=True, clear=True).create(args.venv)
    py = args.venv / "bin" / "python"
    subprocess.run([str(py), "-m", "pip", "install", "-q", "-r", str(REQUIREMENTS)], check=True)
    # a plain directory, not the repository root: pbrl must not be importable in this venv
    got = json.loads(subprocess.run([str(py), "-c", CHECK], check=True, capture_output=True, text=True, cwd="/").stdout)
    print(json.dumps(got, indent=2))
    wrong = {n: (v, got["versions"][n]) for n, v in pins().items() if got["versions"][n].split("+")[0] != v}
    if wrong:
        raise SystemExit(f"installed versions differ from requirements.txt (pinned, installed): {wrong}")
    if got["pbrl_importable"]:
        raise SystemExit("pbrl is importable in the peer venv; it must not be")
    print(f"peer venv ready: {py}")


if __name__ == "__main__":
    sys.exit(main())
