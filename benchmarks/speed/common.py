"""What the parts of the speed benchmark share: where results go, the tasks and conditions, budgets."""

from __future__ import annotations

from pathlib import Path

from pbrl.tasks.registry import BUILTIN

ROOT = Path(__file__).resolve().parents[2]  # this checkout: its code is measured, and results go to benchmarks/results/
TASKS = tuple(BUILTIN)[::-1]  # the task registry's built-in tasks (pbrl/tasks/registry.py), Pendulum-xy first
CONDITIONS = ("return_model", "reward_model", "true_return", "no_memory")
GENERATIONS = {"pendulum_xy": 200, "copy_memory": 600}
QUICK_GENERATIONS = {"pendulum_xy": 40, "copy_memory": 200}
MEMORY_EPISODES = {"pendulum_xy": (3_200, 12_800), "copy_memory": (16_000, 64_000)}  # 100/400 and 500/2000 generations
QUICK_MEMORY_EPISODES = {"pendulum_xy": (1_600, 3_200), "copy_memory": (6_400, 12_800)}
EPISODES_PER_GENERATION = 32  # Table 1: 16 children + 16 parents, both tasks
PER_100K = 100_000
