"""Reanalysis at the speed of the data: the report warm and cold, and the fast test tier, against a baseline.

    python -m benchmarks.reanalysis [--source /work/runs/paper/copy_memory] [--baseline main] [--repeats 3]
                                    [--no-tests] [--out benchmarks/results/reanalysis.md]

Copies 8 logs (seeds 0 and 1 of each condition under --source; read only) into a temporary folder, and
exports the baseline commit (`git archive`) beside it. Each measurement is one fresh `python -m
analysis.report` process, timed from start to exit, for this checkout and for the baseline, interleaved
(A B A B, the fastest of --repeats kept):
    --no-cache        every log read, every figure drawn
    warm              the cache of derived tables filled, and the previous report in the output folder
                      (its figures reused where their data did not change)
The baseline writes its default formats (PNG and PDF); this checkout PNG only (its default once the
command takes `--pdf`), and PNG and PDF warm for comparison. The fast tier is `python -m pytest -m "not
slow"` with the project's addopts (2 workers), once per tree. Each row carries the load average at its
start: on a shared machine compare rows of the same call only.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CONDITIONS = ("return_model", "reward_model", "true_return", "no_memory")


def machine() -> dict:
    model = next((ln.split(":", 1)[1].strip() for ln in open("/proc/cpuinfo") if ln.startswith("model name")), "?")
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True, text=True)
    return {"cpu": model, "cores": os.cpu_count(), "loadavg": os.getloadavg(), "commit": commit.stdout.strip()}


def copy_logs(source: Path, dest: Path, seeds=(0, 1)) -> list[Path]:
    """Seeds `seeds` of each condition's log under `source`, copied to dest/<condition>/seed<s>/log.mcap."""
    copied = []
    for condition in CONDITIONS:
        for seed in seeds:
            log = source / condition / f"seed{seed}" / "log.mcap"
            if log.is_file():
                target = dest / condition / f"seed{seed}" / "log.mcap"
                target.parent.mkdir(parents=True)
                shutil.copyfile(log, target)
                copied.append(target)
    return copied


def export_tree(ref: str, dest: Path) -> Path:
    """The files of commit `ref` in `dest` (git archive: the repository itself is not touched)."""
    dest.mkdir(parents=True)
    archive = subprocess.run(["git", "archive", ref], cwd=ROOT, capture_output=True, check=True).stdout
    subprocess.run(["tar", "-x", "-C", str(dest)], input=archive, check=True)
    return dest


def timed(cmd: list[str], tree: Path) -> dict:
    """Wall seconds of one process run in `tree` (its own code first on the path), with the load at its start."""
    env = {**os.environ, "PYTHONPATH": str(tree)}
    load = os.getloadavg()[0]
    start = time.perf_counter()
    done = subprocess.run(cmd, cwd=tree, env=env, capture_output=True, text=True)
    wall = time.perf_counter() - start
    if done.returncode not in (0, 1) or (done.returncode and "pytest" not in cmd):
        raise SystemExit(f"{' '.join(cmd)} exited {done.returncode}:\n{done.stderr[-2000:]}")
    return {"wall_s": wall, "load": load, "stdout": done.stdout[-3000:]}


def report_variants(runs: Path, work: Path, trees: dict[str, Path]) -> dict[str, tuple[Path, list[str]]]:
    """name: (tree, command) of each report measured."""
    py = [sys.executable, "-m", "analysis.report", str(runs), "--no-progress"]
    variants = {}
    for name, tree in trees.items():
        formats = ["--formats", "png,pdf"] if name == "baseline" else ["--formats", "png"]
        variants[f"{name}: report --no-cache"] = (tree, [*py, "-o", str(work / f"{name}-nc"), "--no-cache", *formats])
        warm = [*py, "-o", str(work / f"{name}-warm"), "--cache-dir", str(work / f"{name}-cache"), *formats]
        variants[f"{name}: report, warm"] = (tree, warm)
        if name != "baseline":
            pdf = [*py, "-o", str(work / f"{name}-warm-pdf"), "--cache-dir", str(work / f"{name}-cache")]
            variants[f"{name}: report, warm, PNG and PDF"] = (tree, [*pdf, "--formats", "png,pdf"])
    return variants


def measure_reports(runs: Path, work: Path, trees: dict[str, Path], repeats: int) -> dict[str, list[dict]]:
    variants = report_variants(runs, work, trees)
    for name, (tree, cmd) in variants.items():  # fill the caches and the previous reports: not timed
        if "warm" in name:
            timed(cmd, tree)
    out: dict[str, list[dict]] = {name: [] for name in variants}
    for r in range(repeats):
        for name, (tree, cmd) in variants.items():
            m = timed(cmd, tree)
            out[name].append(m)
            print(f"repeat {r + 1}/{repeats} {name}: {m['wall_s']:.2f} s (load {m['load']:.2f})", file=sys.stderr)
    return out


def measure_tests(trees: dict[str, Path]) -> dict[str, dict]:
    out = {}
    for name, tree in trees.items():
        m = timed([sys.executable, "-m", "pytest", "-m", "not slow", "-p", "no:cacheprovider"], tree)
        lines = [ln for ln in m.pop("stdout").splitlines() if re.search(r"\d+ (passed|failed)", ln)]
        m["summary"] = lines[-1].strip("= ") if lines else "?"
        out[name] = m
        print(f"{name}: fast tier {m['wall_s']:.1f} s: {m['summary']}", file=sys.stderr)
    return out


def markdown(result: dict) -> str:
    m = result["machine"]
    lines = [
        f"`python -m benchmarks.reanalysis`: {result['logs']} Copy Memory logs of 100k episodes "
        f"({result['log_bytes'] / 1e6:.0f} MB); this checkout {m['commit']} against `{result['baseline']}`; "
        f"{m['cpu']}, {m['cores']} cores; load average {m['loadavg'][0]:.2f} at the start, "
        f"{result['loadavg_end'][0]:.2f} at the end; fastest of {result['repeats']}, interleaved.",
        "",
        "| measurement | wall s (fastest) | all runs s | load at its start | vs --no-cache of the same tree |",
        "| --- | ---: | --- | ---: | ---: |",
    ]
    reports = result["reports"]
    for name, ms in reports.items():
        best = min(ms, key=lambda x: x["wall_s"])
        base = min(x["wall_s"] for x in reports[f"{name.split(':')[0]}: report --no-cache"])
        runs = ", ".join(f"{x['wall_s']:.2f}" for x in ms)
        ratio = "" if "--no-cache" in name else f"{100 * best['wall_s'] / base:.0f} %"
        lines.append(f"| {name} | {best['wall_s']:.2f} | {runs} | {best['load']:.2f} | {ratio} |")
    for name, t in result.get("tests", {}).items():
        lines.append(
            f'| {name}: `pytest -m "not slow"` (2 workers) | {t["wall_s"]:.1f} | {t["summary"]} | {t["load"]:.2f} | |'
        )
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m benchmarks.reanalysis", description=__doc__.split("\n\n")[0])
    p.add_argument(
        "--source", type=Path, default=Path("/work/runs/paper/copy_memory"), help="<condition>/seed<s>/log.mcap"
    )
    p.add_argument("--baseline", default="main", help="the commit to compare with")
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--no-tests", action="store_true", help="leave the fast test tier out")
    p.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results" / "reanalysis.md")
    args = p.parse_args(argv)
    result = {"machine": machine(), "baseline": args.baseline, "repeats": args.repeats}
    with tempfile.TemporaryDirectory(prefix="pbrl-reanalysis-") as tmp:
        work = Path(tmp)
        logs = copy_logs(args.source, work / "runs")
        if not logs:
            raise SystemExit(f"no <condition>/seed<s>/log.mcap under {args.source}")
        result["logs"], result["log_bytes"] = len(logs), sum(x.stat().st_size for x in logs)
        trees = {"baseline": export_tree(args.baseline, work / "baseline"), "this": ROOT}
        result["reports"] = measure_reports(work / "runs", work, trees, args.repeats)
        if not args.no_tests:
            result["tests"] = measure_tests(trees)
    result["loadavg_end"] = os.getloadavg()
    for ms in result["reports"].values():
        for x in ms:
            x.pop("stdout", None)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.with_suffix(".json").write_text(json.dumps(result, indent=1) + "\n")
    text = markdown(result)
    args.out.write_text(text)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
