"""The return model's training step and prediction, before and after, on one core: ms, FLOPs, GFLOP/s.

    python -m benchmarks.tcn_step [--before 616c425] [--cpu 0] [--reps 15]

For each of Table 1's four model sizes (Pendulum-xy and Copy Memory, return and reward model) it
times, interleaved in one process on one torch thread:
  - a training step: `ReturnModel.train_round(1)`, i.e. one minibatch of 16 pairs (32 episodes)
    drawn from the buffer, forward, Bradley-Terry loss, backward, Adam, the step's accuracy;
  - a prediction: `ReturnModel.predict` of 40 episodes (no grad), as a generation makes (32 + 8).
"before" is pbrl/models/tcn.py and pbrl/models/return_model.py as of git revision --before (loaded from
git into their own modules), "after" the working tree. Times are CPU time of this thread
(time.thread_time, robust to other processes on a shared core), the median and the minimum over
--reps rounds.

FLOPs: counted with torch.utils.flop_counter.FlopCounterMode (the products the code runs, padding
columns included) and by hand (the useful multiply-adds of the net, 2 per multiply-add); GFLOP/s
are useful FLOPs over the median time. For the arithmetic limit, the last table times torch.matmul
on this core for the GEMM of each size's widest convolution in im2col shape (M = B*T steps,
K = C_in*kernel, N = C), in the rows orientation (M x K) @ (K x N) and in the channels-first one
(N x K) @ (K x M) that the new code runs.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import time
import types
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import torch

ROOT = Path(__file__).resolve().parents[1]
SIZES = [  # name, (in_channels, channels, levels, kernel), T
    ("pendulum_xy return", (3, 12, 3, 7), 200),
    ("pendulum_xy reward", (3, 32, 3, 1), 200),
    ("copy_memory return", (2, 4, 2, 7), 7),
    ("copy_memory reward", (2, 10, 2, 1), 7),
]
PAIRS, PREDICT = 16, 40


def load_before(rev: str) -> types.ModuleType:
    """pbrl.models.return_model as of `rev`, importing pbrl.models.tcn as of `rev` (the rest is today's)."""

    def source(path: str) -> str:
        return subprocess.run(
            ["git", "show", f"{rev}:{path}"], cwd=ROOT, check=True, capture_output=True, text=True
        ).stdout

    tcn = types.ModuleType("before_tcn")
    sys.modules["before_tcn"] = tcn  # dataclasses look their module up
    exec(compile(source("pbrl/models/tcn.py"), f"{rev}:pbrl/models/tcn.py", "exec"), tcn.__dict__)
    saved = sys.modules.get("pbrl.models.tcn")
    sys.modules["pbrl.models.tcn"] = tcn
    try:
        rm = types.ModuleType("before_return_model")
        sys.modules["before_return_model"] = rm
        exec(compile(source("pbrl/models/return_model.py"), f"{rev}:pbrl/models/return_model.py", "exec"), rm.__dict__)
    finally:
        sys.modules["pbrl.models.tcn"] = saved
    return rm


def config(spec: tuple[int, int, int, int]) -> SimpleNamespace:
    """What ReturnModel reads of a RunConfig (the defaults of conf/: lr 3e-3, 16 pairs, one member)."""
    _, channels, levels, kernel = spec
    return SimpleNamespace(
        model_spec=SimpleNamespace(channels=channels, levels=levels, kernel_size=kernel),
        # obs_action: the model reads T steps, the same (T, C) inputs the "before" revisions read
        model=SimpleNamespace(ensemble=1, init="normal_0.01", dropout=0.0, input="obs_action"),
        train=SimpleNamespace(batch_size=PAIRS, label_noise=0.0, lr=3e-3),
    )


class Episodes:
    def __init__(self, features: np.ndarray):
        self._features, self.lengths = features, np.full(len(features), features.shape[1])

    def features(self, mode: str | None = None):
        """Before (no mode): the (N, T, C) array; after: (x, lengths) as pbrl.evolution.rollout.Episodes gives."""
        return self._features if mode is None else (self._features, self.lengths)


def make(module, spec, steps: int):
    from pbrl import rng as rngs

    model = module.ReturnModel(config(spec), spec[0] - 1, 1, steps, rngs.streams(0))
    data = np.random.default_rng(1)
    x_a, x_b = data.normal(size=(2, 64, steps, spec[0])).astype(np.float32)
    model.add(x_a, x_b, data.choice([0.0, 1.0], size=64).astype(np.float32))
    return model


def thread_ms(fn, calls: int) -> float:
    t = time.thread_time()
    for _ in range(calls):
        fn()
    return (time.thread_time() - t) / calls * 1e3


def flops(fn) -> int:
    from torch.utils.flop_counter import FlopCounterMode, register_flop_formula

    if not _registered:  # the in-place accumulation the tap products use is not in torch's registry
        register_flop_formula(torch.ops.aten.addmm_)(
            lambda self, a, b, *args, out_shape=None, **kw: 2 * a[0] * a[1] * b[1]
        )
        register_flop_formula(torch.ops.aten.baddbmm_)(
            lambda self, a, b, *args, out_shape=None, **kw: 2 * a[0] * a[1] * a[2] * b[2]
        )
        _registered.append(True)
    with FlopCounterMode(display=False) as counter:
        fn()
    return counter.get_total_flops()


_registered: list = []


def useful_flops(spec: tuple[int, int, int, int], episodes: int, steps: int, backward: bool) -> int:
    """`benchmarks.speed.tcn_flops` for a size of SIZES."""
    from benchmarks.speed import tcn_flops
    from pbrl.models.tcn import TCNSpec

    return tcn_flops(TCNSpec(*spec), episodes, steps, train=backward)


def gemm_ms(m: int, k: int, n: int, reps: int) -> tuple[float, float]:
    a, b = torch.randn(m, k), torch.randn(k, n)
    at, bt = b.t().contiguous(), a.t().contiguous()  # channels-first: (N, K) @ (K, M)
    calls = max(1, int(2e8 / (2 * m * k * n + 1e5)))
    rows = min(thread_ms(lambda: torch.matmul(a, b), calls) for _ in range(reps))
    cf = min(thread_ms(lambda: torch.matmul(at, bt), calls) for _ in range(reps))
    return rows, cf


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--before", default="616c425", help="git revision of the 'before' tcn.py and return_model.py")
    parser.add_argument("--cpu", type=int, default=None, help="pin this process to one CPU (os.sched_setaffinity)")
    parser.add_argument("--reps", type=int, default=15, help="interleaved rounds per measurement")
    args = parser.parse_args()
    if args.cpu is not None:
        os.sched_setaffinity(0, {args.cpu})
    torch.set_num_threads(1)
    sys.path.insert(0, str(ROOT))
    import pbrl.models.return_model as after

    before = load_before(args.before)
    data = np.random.default_rng(2)
    rows, gemms = [], []
    for name, spec, steps in SIZES:
        models = {"before": make(before, spec, steps), "after": make(after, spec, steps)}
        rngs = {k: np.random.default_rng(3) for k in models}
        eps = Episodes(data.normal(size=(PREDICT, steps, spec[0])).astype(np.float32))
        step = {k: (lambda m=m, r=rngs[k]: m.train_round(1, r, 0)) for k, m in models.items()}
        pred = {k: (lambda m=m: m.predict(eps, 0)) for k, m in models.items()}
        calls = 5 if steps > 50 else 40
        for fn in (*step.values(), *pred.values()):
            thread_ms(fn, calls)  # warm up
        times = {(what, k): [] for what in ("step", "predict") for k in models}
        for _ in range(args.reps):
            for k in models:
                times["step", k].append(thread_ms(step[k], calls))
                times["predict", k].append(thread_ms(pred[k], calls))
        useful = {
            "step": useful_flops(spec, 2 * PAIRS, steps, True),
            "predict": useful_flops(spec, PREDICT, steps, False),
        }
        for what, fns in (("step", step), ("predict", pred)):
            counted = {k: flops(fn) for k, fn in fns.items()}
            med = {k: statistics.median(times[what, k]) for k in models}
            rows.append(
                (
                    name,
                    what,
                    *(med[k] for k in models),
                    *(min(times[what, k]) for k in models),
                    med["before"] / med["after"],
                    useful[what],
                    *(counted[k] for k in models),
                    *(useful[what] / med[k] / 1e6 for k in models),
                )
            )
        c_in, c, _, kernel = spec
        widest = max(c_in, c) * kernel
        gemms.append((name, 2 * PAIRS * steps, widest, c, *gemm_ms(2 * PAIRS * steps, widest, c, args.reps)))

    print(
        f"one torch thread, cpu {args.cpu if args.cpu is not None else 'any'}; before = {args.before}, after = working tree; "
        f"ms are thread CPU time, median (min) of {args.reps} interleaved rounds\n"
    )
    head = f"{'model':20} {'what':8} {'before ms':>16} {'after ms':>16} {'speed-up':>8} {'useful MFLOP':>12} {'counted before':>14} {'counted after':>13} {'GFLOP/s before':>14} {'after':>6}"
    print(head)
    print("-" * len(head))
    for r in rows:
        name, what, mb, ma, nb, na, up, useful, cb, ca, gb, ga = r
        print(
            f"{name:20} {what:8} {mb:8.2f} ({nb:5.2f}) {ma:8.2f} ({na:5.2f}) {up:7.2f}x {useful / 1e6:12.2f} {cb / 1e6:14.2f} {ca / 1e6:13.2f} {gb:14.1f} {ga:6.1f}"
        )
    print("\n'what': step = one training step on 16 pairs (32 episodes); predict = 40 episodes, no grad.")
    print(
        "'useful MFLOP': by hand (useful_flops); 'counted': FlopCounterMode over the code as run (after: padding columns included)."
    )
    c_in, c, levels, kernel = SIZES[0][1]
    n = 2 * PAIRS * SIZES[0][2]
    print(f"\nBy hand, Pendulum-xy return model, one step on {n} steps (2 FLOPs per multiply-add):")
    print(
        f"  forward: level 0 conv1 2*{n}*{c_in}*{kernel}*{c} + conv2 2*{n}*{c}*{kernel}*{c} + 1x1 2*{n}*{c_in}*{c}"
        f" + levels 1-2 4*(2*{n}*{c}*{kernel}*{c}) + head 2*{n}*{c} = {useful_flops(SIZES[0][1], 2 * PAIRS, SIZES[0][2], False) / 1e6:.2f} MFLOP"
    )
    print(
        f"  backward: weight gradients as much again, input gradients of all but the two layers reading x: total {useful_flops(SIZES[0][1], 2 * PAIRS, SIZES[0][2], True) / 1e6:.2f} MFLOP"
    )
    print("\nThe arithmetic limit: torch.matmul on this core for each size's widest convolution as one GEMM")
    head = f"{'model':20} {'M=B*T':>6} {'K=C_in*k':>8} {'N=C':>4} {'rows ms':>8} {'GFLOP/s':>8} {'chan-first ms':>13} {'GFLOP/s':>8}"
    print(head)
    print("-" * len(head))
    for name, m, k, n_, rows_ms, cf_ms in gemms:
        fl = 2 * m * k * n_
        print(
            f"{name:20} {m:6d} {k:8d} {n_:4d} {rows_ms:8.3f} {fl / rows_ms / 1e6:8.1f} {cf_ms:13.3f} {fl / cf_ms / 1e6:8.1f}"
        )


if __name__ == "__main__":
    main()
