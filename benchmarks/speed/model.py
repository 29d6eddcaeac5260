"""The model's share: achieved GFLOP/s of the TCN against a plain matmul on the same core."""

from __future__ import annotations

import math
import time

from benchmarks.speed.common import EPISODES_PER_GENERATION
from benchmarks.speed.runs import compose


def model_throughput(
    task: str = "pendulum_xy",
    condition: str = "return_model",
    calls: int = 20,
    repeats: int = 3,
    predict_episodes: int = 40,
    seed: int = 0,
) -> dict:
    """GFLOP/s of the return model's training step and prediction, beside torch.matmul's.

    The model is the condition's (`pbrl.models.factory.make`, the run's config), its buffer filled with
    256 pairs of real episodes (one rollout of `predict_episodes` random policies, labelled by their
    true returns). Training step: `ReturnModel.train_round` (a minibatch of train.batch_size pairs
    per member, both sides in one forward, backward, Adam) timed over `calls` steps; prediction:
    `ReturnModel.predict` on the `predict_episodes` episodes (no grad), `calls` times. The fastest
    of `repeats` is kept. FLOPs of one call: the net's useful ones (`tcn_flops`; the tests check
    the count against FlopCounterMode on the straightforward conv1d net). The matmul reference
    runs GEMMs of the same total FLOPs in the im2col shape of the blocks' convolutions
    (M = episodes x T, K = channels x kernel size, N = channels), and one 1024^3 GEMM."""
    import numpy as np
    import torch

    from pbrl import rng as rngs
    from pbrl.evolution.policy import PolicySpec, init_population
    from pbrl.evolution.rollout import rollout
    from pbrl.models import factory, model_input
    from pbrl.tasks.registry import make_vec, task_env

    cfg = compose(task, condition, EPISODES_PER_GENERATION, seed)
    torch.set_num_threads(cfg.threads)
    te = task_env(cfg.task)
    streams = rngs.streams(seed)
    model = factory.make(cfg, te.obs_dim, te.act_dim, te.steps, streams)
    spec = PolicySpec(te.obs_dim, te.act_dim, cfg.history, tuple(cfg.task.hidden))
    n = predict_episodes
    env = make_vec(cfg.task, n)
    eps = rollout(
        env,
        spec,
        init_population(spec, n, streams["policy_init"]),
        rngs.reset_seeds(streams["train_seeds"], n),
        te.steps,
    )
    env.close()
    features, lengths = model_input.of_episodes(model.input, eps)  # (n, T', C): T' = T + 1 with the paper's input
    steps = features.shape[1]  # the steps the TCN reads
    pick = np.random.default_rng(seed)
    a, b = pick.integers(0, n, 256), pick.integers(0, n, 256)
    ra, rb = eps.returns[a], eps.returns[b]
    model.add(features[a], features[b], np.where(ra > rb, 1.0, np.where(ra < rb, 0.0, 0.5)), lengths[a], lengths[b])
    train_rng = np.random.default_rng(seed + 1)

    def train() -> None:
        model.train_round(1, train_rng, 0)

    def predict() -> None:
        model.predict(eps, 0)

    tcn = model.spec
    episodes = {"train": 2 * cfg.train.batch_size * model.members, "predict": n}
    out = {
        "task": task,
        "condition": condition,
        "members": model.members,
        "steps": steps,
        "model_input": model.input,
        "tcn": {
            "in_channels": tcn.in_channels,
            "channels": tcn.channels,
            "levels": tcn.levels,
            "kernel_size": tcn.kernel_size,
        },
    }
    for name, call in (("train", train), ("predict", predict)):
        call()  # warm-up: first-call costs (oneDNN primitives) stay out
        flops = tcn_flops(tcn, episodes[name], steps, train=name == "train")
        best = math.inf
        for _ in range(repeats):
            t0 = time.perf_counter()
            for _ in range(calls):
                call()
            best = min(best, (time.perf_counter() - t0) / calls)
        m, k, nn = episodes[name] * steps, tcn.channels * tcn.kernel_size, tcn.channels
        gemm = matmul_gflops(m, k, nn, flops, repeats)
        out[name] = {
            "episodes": episodes[name],
            "flops": flops,
            "ms": 1e3 * best,
            "gflops": flops / best / 1e9,
            "gemm_shape": [m, k, nn],
            "gemm_gflops": gemm,
            "ms_at_gemm_rate": 1e3 * flops / (gemm * 1e9),
            "gap": gemm / (flops / best / 1e9),
        }
    out["large_gemm_gflops"] = matmul_gflops(1024, 1024, 1024, 2 * 1024**3, repeats)
    return out


def tcn_flops(tcn, episodes: int, steps: int, train: bool) -> int:
    """The useful FLOPs (2 per multiply-add) of the TCN's convolutions, 1x1 downsample and head over
    `episodes` episodes of `steps` steps; train: the forward, then the weight gradients (as much
    again) and the input gradients of every layer except the two that read the net's input."""
    c_in, c, k = tcn.in_channels, tcn.channels, tcn.kernel_size
    first = 2 * c_in * k * c + (2 * c_in * c if c_in != c else 0)  # level 0's first conv and its downsample
    per_step = first + 2 * c * k * c + (tcn.levels - 1) * 2 * (2 * c * k * c) + 2 * c  # + the other convs + the head
    return episodes * steps * (3 * per_step - first if train else per_step)


def matmul_gflops(m: int, k: int, n: int, flops: float, repeats: int = 3) -> float:
    """GFLOP/s of torch.matmul (one thread, float32) on (m, k) @ (k, n), repeated until the product
    of 2mkn and the repeats reaches `flops`; the fastest of `repeats` timings."""
    import torch

    torch.set_num_threads(1)
    gen = torch.Generator().manual_seed(0)
    x, w = torch.randn(m, k, generator=gen), torch.randn(k, n, generator=gen)
    out = torch.empty(m, n)
    reps = max(1, round(flops / (2 * m * k * n)))
    torch.matmul(x, w, out=out)
    best = math.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(reps):
            torch.matmul(x, w, out=out)
        best = min(best, time.perf_counter() - t0)
    return 2 * m * k * n * reps / best / 1e9
