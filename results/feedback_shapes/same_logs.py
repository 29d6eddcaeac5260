"""The defaults log what they logged before issue 24, byte for byte.

    python results/feedback_shapes/same_logs.py run OUT        # short runs with the pbrl on PYTHONPATH
    python results/feedback_shapes/same_logs.py compare A B    # every message's topic, sequence and bytes

Used with `git archive ba7ace7 pbrl pipelines conf tests/helpers.py | tar -x -C /tmp/base` and
PYTHONPATH=/tmp/base for the old side (README of this folder).
"""

import sys
from pathlib import Path

RUNS = {
    "cm": ["task=copy_memory", "budget.episodes=640", "seed=1", "checkpoint.every=7"],
    "pxy": ["task=pendulum_xy", "budget.episodes=320", "seed=2"],
    "cm_ens": [
        "task=copy_memory",
        "budget.episodes=320",
        "model.ensemble=3",
        "query=entropy",
        "teacher=stochastic",
        "schedule=fixed_rate",
    ],
    "pxy_reward": [
        "task=pendulum_xy",
        "condition=reward_model",
        "budget.episodes=160",
        "teacher=equal",
        "train.label_noise=0.1",
    ],
    "cm_true": ["task=copy_memory", "condition=true_return", "budget.episodes=320"],
}


def run(out: Path) -> None:
    import pbrl

    sys.path.insert(0, str(Path(pbrl.__file__).resolve().parents[1] / "tests"))
    from helpers import compose_run

    from pbrl.loop import run as train

    for name, overrides in RUNS.items():
        train(compose_run(overrides), out / name)


def compare(a: Path, b: Path) -> bool:
    from mcap.reader import make_reader

    from pbrl.log.reader import read_metadata

    def raw(p):
        with open(p, "rb") as f:
            return [(c.topic, m.sequence, m.data) for _, c, m in make_reader(f).iter_messages(log_time_order=False)]

    same = True
    for name in RUNS:
        ra, rb = raw(a / name / "log.mcap"), raw(b / name / "log.mcap")
        ma, mb = read_metadata(a / name / "log.mcap"), read_metadata(b / name / "log.mcap")
        differ = sorted(k for k in ma.keys() | mb.keys() if ma.get(k) != mb.get(k))
        print(
            f"{name}: {len(ra)} messages, identical bytes: {ra == rb}; metadata keys that differ: {', '.join(differ) or 'none'}"
        )
        same = same and ra == rb
    return same


if __name__ == "__main__":
    if sys.argv[1] == "run":
        run(Path(sys.argv[2]))
    else:
        sys.exit(0 if compare(Path(sys.argv[2]), Path(sys.argv[3])) else 1)
