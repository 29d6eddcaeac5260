"""The return model's cost per generation as an ensemble of K members (`--ensembles 1 3 5`)."""

from __future__ import annotations

from benchmarks.speed.runs import timed_run


def ensemble_costs(tasks: list[str], generations: dict[str, int], sizes: list[int], repeats: int = 2) -> dict:
    """Cost per generation of the return model as an ensemble of K members (`model.ensemble`, one
    batched net), K = 1 being today's single model (the same numbers as before the ensemble). The
    same seed for every K; the fastest of `repeats` runs is kept. Preferences per generation are
    printed beside it: a better or worse model asks more or fewer, and each costs one Adam step."""
    rows = []
    for task in tasks:
        timed_run(task, "return_model", 1, extra=(f"model.ensemble={max(sizes)}",))  # warm-up
        for k in sizes:
            best = min(
                (
                    timed_run(task, "return_model", generations[task], extra=(f"model.ensemble={k}",))
                    for _ in range(repeats)
                ),
                key=lambda r: r["wall_s"],
            )
            rows.append(
                {
                    "task": task,
                    "ensemble": k,
                    **{
                        key: best[key]
                        for key in (
                            "generations",
                            "ms_per_generation",
                            "cpu_ms_per_generation",
                            "preferences_per_generation",
                            "s_per_100k_train_episodes",
                        )
                    },
                }
            )
            print(
                f"{task:12s} K={k}  {best['ms_per_generation']:7.2f} ms/gen ({best['cpu_ms_per_generation']:6.2f} CPU)  "
                f"{best['preferences_per_generation']:.2f} preferences/gen",
                flush=True,
            )
    for r in rows:
        one = next(x for x in rows if x["task"] == r["task"] and x["ensemble"] == 1) if 1 in sizes else None
        r["cpu_vs_single"] = r["cpu_ms_per_generation"] / one["cpu_ms_per_generation"] if one else None
    return {"ensembles": rows}


def ensemble_markdown(result: dict) -> str:
    lines = [
        "| task | K | generations | ms per generation | CPU ms per generation | CPU vs K = 1 | preferences per generation |",
        "| --- | --- | --- | --- | --- | --- | --- |",
    ]
    for r in result["ensembles"]:
        ratio = f"{r['cpu_vs_single']:.2f}x" if r["cpu_vs_single"] else "–"
        lines.append(
            f"| {r['task']} | {r['ensemble']} | {r['generations']} | {r['ms_per_generation']:.1f} | {r['cpu_ms_per_generation']:.1f} | {ratio} | {r['preferences_per_generation']:.2f} |"
        )
    m = result["machine"]
    lines += [
        "",
        f"One process pinned to one CPU; {m.get('cpu', '')}; load average (1, 5, 15 min) at the start {m.get('loadavg_start', '')}, at the end {result['loadavg_end']}; CPU times are this process's own.",
    ]
    return "\n".join(lines) + "\n"
