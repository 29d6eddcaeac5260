"""Page latency of teacher=human: time from an answer (the click) to the next query on screen.

    python -m benchmarks.label_page [--episodes 640] [--task copy_memory]

Runs a real `teacher=human` run in this process and answers every query in headless Chromium
(chromium-headless-shell + playwright) with the oracle's label as fast as the page allows. For
each answer, the page's own clock (performance.now()) gives click -> next pair drawn; printed as
median / 90th percentile / max, split into answers followed by a query of the same generation
and those followed by the next generation's first query (a GA generation and a training round in
between). Also the time a person would need for a whole run at a given seconds per answer.
"""

from __future__ import annotations

import argparse
import shutil
import statistics
import sys
import tempfile
import threading
from pathlib import Path

import numpy as np

BUTTONS = {"first": "Left is better", "second": "Right is better", "tie": "Equal", "skip": "Can't tell"}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m benchmarks.label_page", description=__doc__.split("\n\n")[0])
    p.add_argument("--episodes", type=int, default=640)
    p.add_argument("--task", default="copy_memory")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument(
        "--full-run-preferences",
        type=int,
        default=7300,
        help="preferences of a default run (docs/method.md: Copy Memory, 100k episodes, seed 0)",
    )
    args = p.parse_args(argv)
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
    from helpers import compose_run
    from playwright.sync_api import sync_playwright

    import pbrl.feedback.human.teacher as human_teacher
    from pbrl.loop import run

    urls: list[str] = []
    human_teacher._announce = urls.append
    out = Path(tempfile.mkdtemp(prefix="label_page_"))
    cfg = compose_run([f"task={args.task}", f"budget.episodes={args.episodes}", f"seed={args.seed}", "teacher=human"])
    result: dict = {}
    thread = threading.Thread(target=lambda: result.setdefault("summary", run(cfg, out / "run")), daemon=True)
    thread.start()
    while not urls:
        thread.join(0.02)
    gens: dict[int, int] = {}
    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=shutil.which("chromium-headless-shell"), args=["--no-sandbox"])
        page = browser.new_page()
        page.goto(urls[0].split(": ", 1)[1])
        last = ""
        while thread.is_alive():
            try:
                page.wait_for_function(
                    "p => { const q = document.querySelector('#pair').dataset.queryId; return q !== '' && q !== p; }",
                    arg=last,
                    timeout=500,
                )
            except Exception:
                continue
            pair = page.locator("#pair")
            last = pair.get_attribute("data-query-id")
            gens[int(last)] = int(pair.get_attribute("data-generation"))
            page.locator(f'button[aria-label="{BUTTONS["first"]}"]').click()
        times = page.evaluate("() => window.pbrl")
        browser.close()
    thread.join()
    shown = {int(k): v for k, v in times["shown"].items()}
    answered = {int(k): v for k, v in times["answered"].items()}
    same, across = [], []
    for q, t in answered.items():
        if q + 1 in shown:
            (same if gens[q + 1] == gens[q] else across).append(shown[q + 1] - t)
    s = result["summary"]
    print(
        f"{args.task}, {args.episodes} training episodes, seed {args.seed}: {s.preferences} preferences answered in {s.wall_s:.1f} s"
    )
    for name, x in (("same generation", same), ("next generation", across), ("all", same + across)):
        if x:
            print(
                f"  answer -> next query on screen, {name}: n={len(x)} median {statistics.median(x):.1f} ms, "
                f"p90 {np.percentile(x, 90):.1f} ms, max {max(x):.1f} ms"
            )
    wait_s = statistics.median(same + across) / 1000
    for per in (3.0, 5.0, 10.0):  # a person's seconds per answer (the Copy Memory animation alone lasts 7 x 0.45 s)
        hours = args.full_run_preferences * (per + wait_s) / 3600
        print(
            f"  a person at {per:.0f} s per answer: {hours:.1f} h for {args.full_run_preferences} preferences (a default 100k-episode run)"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
