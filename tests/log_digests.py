"""The logs of a fixed set of short runs, reduced to digests: what the restructure (issue 27) and
every later change must leave as it is, or say so and regenerate.

    python tests/log_digests.py record    # write tests/data/log_digests.json (before a move)
    python tests/log_digests.py check     # compare (tests/test_log_digests.py does it too)

A digest is SHA-256 over every message's topic, sequence and bytes in file order, then the
metadata records (name, sorted entries) without the keys that name the machine, the commit or
the time; a run's wall time is never inside a message.
"""

from __future__ import annotations

import hashlib
import json
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DIGESTS = ROOT / "tests" / "data" / "log_digests.json"

# every condition on both built-in tasks, rankings (Plackett-Luce and implied pairs), graded pairs,
# a noisy teacher with ensemble disagreement queries, a gymnasium preset
RUNS: dict[str, list[str]] = {
    "cm_return": ["task=copy_memory", "budget.episodes=640", "seed=1", "checkpoint.every=7"],
    "cm_reward": ["task=copy_memory", "condition=reward_model", "budget.episodes=320"],
    "cm_true": ["task=copy_memory", "condition=true_return", "budget.episodes=320"],
    "cm_memoryless": ["task=copy_memory", "condition=no_memory", "budget.episodes=320"],
    "pxy_return": ["task=pendulum_xy", "budget.episodes=160", "seed=2"],
    "pxy_reward": [
        "task=pendulum_xy",
        "condition=reward_model",
        "budget.episodes=160",
        "teacher=equal",
        "train.label_noise=0.1",
    ],
    "pxy_true": ["task=pendulum_xy", "condition=true_return", "budget.episodes=160"],
    "pxy_memoryless": ["task=pendulum_xy", "condition=no_memory", "budget.episodes=160"],
    "cm_rank4": ["task=copy_memory", "+shape=rank4", "budget.episodes=640", "seed=3"],
    "cm_rank4_pairwise": ["task=copy_memory", "+shape=rank4_pairwise", "budget.episodes=640", "seed=3"],
    "cm_graded": ["task=copy_memory", "+shape=graded", "budget.episodes=640", "seed=4"],
    "cm_noisy_ensemble": [
        "task=copy_memory",
        "budget.episodes=320",
        "teacher=mistake",
        "model.ensemble=3",
        "query=disagreement",
    ],
    "cm_stochastic_entropy": [
        "task=copy_memory",
        "budget.episodes=320",
        "model.ensemble=3",
        "query=entropy",
        "teacher=stochastic",
        "schedule=fixed_rate",
    ],
    "gym_cartpole": ["task=cartpole_positions", "budget.episodes=160"],
}
VOLATILE = {
    "commit",
    "git",
    "host",
    "hostname",
    "machine",
    "started",
    "time",
    "date",
    "python",
    "versions",
    "pid",
    "wall_s",
}


def digest(path: Path) -> dict[str, object]:
    from mcap.reader import make_reader

    h = hashlib.sha256()
    n = 0
    with open(path, "rb") as f:
        reader = make_reader(f)
        for _, channel, message in reader.iter_messages(log_time_order=False):
            h.update(
                channel.topic.encode()
                + b"\0"
                + message.sequence.to_bytes(8, "little")
                + len(message.data).to_bytes(8, "little")
                + message.data
            )
            n += 1
        meta = sorted(
            (m.name, sorted((k, v) for k, v in m.metadata.items() if k not in VOLATILE and k != "pbrl_sha256"))
            for m in reader.iter_metadata()
        )
    return {"messages": n, "sha256": h.hexdigest(), "metadata": hashlib.sha256(json.dumps(meta).encode()).hexdigest()}


def run_all(out: Path, names=None) -> dict[str, dict]:
    sys.path.insert(0, str(ROOT / "tests"))
    from helpers import compose_run

    try:
        from pbrl.loop import run as train
    except ImportError:
        from pbrl.loop import run as train
    result = {}
    for name in names or RUNS:
        train(compose_run(RUNS[name]), out / name)
        result[name] = digest(out / name / "log.mcap")
    return result


if __name__ == "__main__":
    with tempfile.TemporaryDirectory() as tmp:
        got = run_all(Path(tmp))
    if sys.argv[1] == "record":
        DIGESTS.write_text(json.dumps(got, indent=1, sort_keys=True) + "\n")
        print(f"recorded {len(got)} runs in {DIGESTS}")
    else:
        want = json.loads(DIGESTS.read_text())
        bad = [k for k in want if want[k] != got.get(k)]
        print("differ:", bad or "none")
        sys.exit(1 if bad else 0)
