"""The report and export with the cache of derived tables (analysis.cache) cold, warm, and bypassed.

    python -m benchmarks.analysis_cache RUNS_DIR [--repeats 1] [--json benchmarks/results/analysis_cache.json]

Each measurement is one fresh `python -m ...` process (imports included, as a user runs it), timed
from start to exit, with its peak memory: the largest resident set of any one of its processes
(ru_maxrss from wait4) and the peak of their sum, sampled every 50 ms from /proc. In each repeat, in
this order:
    report --no-cache       today's path: every log read
    report, cold            an empty cache folder (--cache-dir in a temporary folder): every log
                            read and its tables written
    report, warm            the same cache folder again: no log read
    export --no-arrays, --no-cache and warm   Parquet tables of the same records
    load_dir, --no-cache and warm             `analysis.tables.dataset.load_dir` alone, timed inside the
                            process (imports, metrics and figures left out): the report's reading part
The cache lives in a temporary folder, so nothing is written beside the logs. The fastest of the
repeats is kept for each; the JSON holds every measurement, and a .md beside it the table.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
STEPS = (
    "report --no-cache",
    "report, cold",
    "report, warm",
    "export --no-arrays --no-cache",
    "export --no-arrays, warm",
    "load_dir --no-cache",
    "load_dir, warm",
)


def _tree_rss(root: int) -> int:
    """Resident bytes of `root` and all its descendants (from /proc)."""
    parents: dict[int, int] = {}
    rss: dict[int, int] = {}
    page = os.sysconf("SC_PAGE_SIZE")
    for entry in os.scandir("/proc"):
        if not entry.name.isdigit():
            continue
        try:
            with open(f"/proc/{entry.name}/stat") as f:
                fields = f.read().rsplit(")", 1)[1].split()
            pid = int(entry.name)
            parents[pid], rss[pid] = int(fields[1]), int(fields[21]) * page
        except (OSError, IndexError, ValueError):
            continue
    total, stack = 0, [root]
    children: dict[int, list[int]] = {}
    for pid, ppid in parents.items():
        children.setdefault(ppid, []).append(pid)
    while stack:
        pid = stack.pop()
        total += rss.get(pid, 0)
        stack.extend(children.get(pid, ()))
    return total


def measure(cmd: list[str], child_load: bool = False) -> dict:
    """Wall time, peak RSS of the largest process and of the process tree, of one command
    (child_load: the command prints {"load_s": ...}, which replaces the wall time)."""
    with tempfile.TemporaryFile() as out, tempfile.TemporaryFile() as err:
        start = time.perf_counter()
        proc = subprocess.Popen(cmd, cwd=ROOT, stdout=out, stderr=err)
        peak, done = [0], threading.Event()

        def sample() -> None:
            while not done.wait(0.05):
                peak[0] = max(peak[0], _tree_rss(proc.pid))

        sampler = threading.Thread(target=sample, daemon=True)
        sampler.start()
        _, status, usage = os.wait4(proc.pid, 0)  # its own ru_maxrss (Popen.wait would not give it)
        wall = time.perf_counter() - start
        done.set()
        sampler.join()
        proc.returncode = os.waitstatus_to_exitcode(status)
        out.seek(0), err.seek(0)
        if proc.returncode != 0:
            raise SystemExit(
                f"{' '.join(cmd)} exited {proc.returncode}:\n{err.read().decode(errors='replace')[-2000:]}"
            )
        if child_load:
            wall = json.loads(out.read().decode().strip().splitlines()[-1])["load_s"]
    return {"wall_s": wall, "max_rss_mb": usage.ru_maxrss / 1024, "tree_rss_mb": peak[0] / 2**20}


def child_load(runs: Path, cache: str) -> None:
    """`--child-load`: time load_dir in this process and print {"load_s": ...}."""
    from analysis.tables.cache import Cache
    from analysis.tables.dataset import load_dir

    start = time.perf_counter()
    load_dir(runs, progress=False, cache=None if cache == "none" else Cache(Path(cache)))
    print(json.dumps({"load_s": time.perf_counter() - start}))


def commands(runs: Path, work: Path, cache: Path) -> dict[str, list[str]]:
    py = [sys.executable, "-m"]
    report = [*py, "analysis.report", str(runs), "-o", str(work / "report"), "--no-progress"]
    export = [*py, "analysis.export", str(runs), "-o", str(work / "export"), "--no-arrays", "--no-progress"]
    with_cache = ["--cache-dir", str(cache)]
    return {
        "report --no-cache": [*report, "--no-cache"],
        "report, cold": [*report, *with_cache],
        "report, warm": [*report, *with_cache],
        "export --no-arrays --no-cache": [*export, "--no-cache"],
        "export --no-arrays, warm": [*export, *with_cache],
        "load_dir --no-cache": [*py, "benchmarks.analysis_cache", str(runs), "--child-load", "none"],
        "load_dir, warm": [*py, "benchmarks.analysis_cache", str(runs), "--child-load", str(cache)],
    }


def _folder_bytes(path: Path) -> int:
    return sum(p.stat().st_size for p in path.rglob("*") if p.is_file())


def run(runs: Path, repeats: int) -> dict:
    from analysis.tables.load import find_logs
    from benchmarks.speed import machine

    logs = find_logs(runs)
    if not logs:
        raise SystemExit(f"no log.mcap under {runs}")
    result = {
        "runs_dir": str(runs),
        "logs": len(logs),
        "log_bytes": sum(p.stat().st_size for p in logs),
        "machine": machine(),
        "measurements": {s: [] for s in STEPS},
    }
    env_path = os.environ.get("PYTHONPATH", "")
    os.environ["PYTHONPATH"] = f"{ROOT}{os.pathsep}{env_path}" if env_path else str(ROOT)  # this checkout's analysis
    for r in range(repeats):
        with tempfile.TemporaryDirectory(prefix="pbrl-cache-bench-") as tmp:
            work, cache = Path(tmp), Path(tmp) / "cache"
            for step, cmd in commands(runs, work, cache).items():
                m = measure(cmd, child_load=step.startswith("load_dir"))
                result["measurements"][step].append(m)
                print(
                    f"repeat {r + 1}/{repeats} {step}: {m['wall_s']:.2f} s, peak RSS {m['max_rss_mb']:.0f} MB (tree {m['tree_rss_mb']:.0f} MB)",
                    file=sys.stderr,
                )
            result["cache_bytes"] = _folder_bytes(cache)
            result["export_bytes"] = _folder_bytes(work / "export")
    result["loadavg_end"] = os.getloadavg()
    result["best"] = {s: min(ms, key=lambda m: m["wall_s"]) for s, ms in result["measurements"].items()}
    return result


def table(result: dict) -> str:
    best = result["best"]
    bases = {
        step.split()[0].rstrip(","): m["wall_s"] for step, m in best.items() if "--no-cache" in step
    }  # per command
    m = result["machine"]
    lines = [
        f"`python -m benchmarks.analysis_cache {result['runs_dir']}`: {result['logs']} logs, {result['log_bytes'] / 1e6:.0f} MB; "
        f"cache {result['cache_bytes'] / 1e6:.1f} MB; pbrl {m['git']}; {m['cpu']}, {m['cpus_online']} CPUs online; "
        f"load average {m['loadavg_start'][0]:.2f} at start, {result['loadavg_end'][0]:.2f} at the end; "
        f"fastest of {len(result['measurements']['report, warm'])} repeat(s).",
        "",
        "| command | wall s | vs the same with --no-cache | peak RSS, largest process (MB) | peak RSS, all processes (MB) |",
        "| --- | ---: | ---: | ---: | ---: |",
    ]
    for step, b in best.items():
        ratio = "" if "--no-cache" in step else f"{b['wall_s'] / bases[step.split()[0].rstrip(',')]:.2f}x"
        if step.startswith("load_dir"):
            step += " (in-process, no imports)"
        lines.append(f"| {step} | {b['wall_s']:.2f} | {ratio} | {b['max_rss_mb']:.0f} | {b['tree_rss_mb']:.0f} |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m benchmarks.analysis_cache", description=__doc__.split("\n\n")[0])
    p.add_argument("runs_dir", type=Path, help="a folder of logs (e.g. a sweep folder)")
    p.add_argument(
        "--repeats", type=int, default=1, help="rounds of all five measurements; the fastest of each is kept"
    )
    p.add_argument(
        "--json",
        type=Path,
        default=ROOT / "benchmarks" / "results" / "analysis_cache.json",
        help="where to write every measurement (a .md beside it gets the table)",
    )
    p.add_argument(
        "--child-load", metavar="CACHE", help=argparse.SUPPRESS
    )  # a measurement's process: 'none' or a cache folder
    args = p.parse_args(argv)
    if args.child_load:
        child_load(args.runs_dir, args.child_load)
        return 0
    if args.repeats < 1:
        p.error("--repeats must be >= 1")
    result = run(args.runs_dir.resolve(), args.repeats)
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps(result, indent=1) + "\n")
    text = table(result)
    args.json.with_suffix(".md").write_text(text)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
