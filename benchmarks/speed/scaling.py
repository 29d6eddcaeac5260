"""How the cost of a generation grows with the population and the episode length."""

from __future__ import annotations

from benchmarks.speed.runs import timed_run

SCALING_POINTS = ((16, 200), (64, 200), (256, 200), (16, 500), (16, 1000), (256, 1000))  # (parents P, steps T)
SCALING_CONDITIONS = ("true_return", "return_model")


def scaling(
    points=SCALING_POINTS, conditions=SCALING_CONDITIONS, generations: int = 8, task: str = "pendulum_xy"
) -> dict:
    """Marginal ms per generation at each (P, T): (wall of a (1 + n)-generation run - wall of a
    1-generation run) / n, so set-up, first-call costs and the final log and artifacts drop out."""
    rows = []
    for condition in conditions:
        for population, steps in points:
            one = timed_run(task, condition, 1, population=population, steps=steps)
            more = timed_run(task, condition, 1 + generations, population=population, steps=steps)
            ms = 1e3 * (more["wall_s"] - one["wall_s"]) / generations
            cpu_ms = (
                1e3 * (more["cpu_s"] - one["cpu_s"]) / generations
            )  # what another process's use of the core does not inflate
            train_steps = 2 * population * steps
            rows.append(
                {
                    "task": task,
                    "condition": condition,
                    "population": population,
                    "children": population,
                    "steps": steps,
                    "generations": generations,
                    "train_episodes_per_generation": 2 * population,
                    "eval_episodes_per_generation": more["eval_episodes"] // more["generations"],
                    "ms_per_generation": ms,
                    "cpu_ms_per_generation": cpu_ms,
                    "us_per_train_episode_step": 1e3 * ms / train_steps,
                    "fixed_ms": 1e3 * one["wall_s"] - ms,
                    "preferences_per_generation": more["preferences_per_generation"],
                }
            )
            r = rows[-1]
            print(
                f"scaling {condition:12s} P={population:4d} T={steps:5d}  {ms:8.1f} ms/gen  {r['us_per_train_episode_step']:6.3f} us/episode-step  "
                f"{r['preferences_per_generation']:.1f} prefs/gen",
                flush=True,
            )
    return {"task": task, "generations": generations, "rows": rows}
