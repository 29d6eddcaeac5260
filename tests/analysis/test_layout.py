"""The shape of analysis/ (issue 27): one path without import circles, short functions, no torch on
import, and an API reference page for every module."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
PACKAGE = ROOT / "analysis"
LONGEST = 80  # lines per function, decorators included
ENTRY_POINTS = {"export", "replay", "runs", "label", "stuck", "variants", "calibration_trained"}  # python -m shims


def modules() -> dict[str, Path]:
    out = {}
    for path in PACKAGE.rglob("*.py"):
        name = ".".join(path.relative_to(ROOT).with_suffix("").parts).removesuffix(".__init__")
        out[name] = path
    return out


def imports(name: str, path: Path, known: set[str]) -> set[str]:
    """The analysis modules `name` imports anywhere in its source (deferred imports too), with the
    packages each import loads on the way."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.module and node.module.split(".")[0] == "analysis":
            found |= {node.module} | {f"{node.module}.{a.name}" for a in node.names}
        elif isinstance(node, ast.Import):
            found |= {a.name for a in node.names if a.name.split(".")[0] == "analysis"}
    loaded = set()
    for module in found:
        parts = module.split(".")
        loaded |= {".".join(parts[:i]) for i in range(1, len(parts) + 1)}
    return (loaded & known) - {name}


def test_no_import_circles():
    mods = modules()
    graph = {name: imports(name, path, set(mods)) for name, path in mods.items()}
    state: dict[str, str] = {}

    def visit(node: str, trail: list[str]) -> None:
        state[node] = "open"
        for dep in sorted(graph[node]):
            assert state.get(dep) != "open", "import circle: " + " -> ".join([*trail, node, dep])
            if dep not in state:
                visit(dep, [*trail, node])
        state[node] = "done"

    for name in sorted(graph):
        if name not in state:
            visit(name, [])


def test_no_function_longer_than_80_lines():
    long = []
    for path in [*PACKAGE.rglob("*.py"), *(ROOT / "pbrl").rglob("*.py")]:  # analysis/ and pbrl/
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                start = min([node.lineno, *(d.lineno for d in node.decorator_list)])
                if node.end_lineno - start + 1 > LONGEST:
                    long.append(
                        f"{path.relative_to(ROOT)}:{node.lineno} {node.name} ({node.end_lineno - start + 1} lines)"
                    )
    assert not long, long


def test_the_commands_import_without_torch():
    code = "import sys, analysis.report, analysis.export, analysis.replay, analysis.runs; print('torch' in sys.modules)"
    done = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "False"


def test_every_module_is_in_the_api_reference():
    pages = "\n".join(p.read_text() for p in (ROOT / "docs" / "reference" / "api").glob("*.md"))
    listed = {line.removeprefix("::: ").strip() for line in pages.splitlines() if line.startswith("::: ")}
    shown = {n for n in modules() if n.count(".") >= 1 and not n.endswith("__main__")}
    shown -= {f"analysis.{e}" for e in ENTRY_POINTS}
    shown -= {"analysis.tables", "analysis.metrics", "analysis.figures", "analysis.commands"}  # package docstrings only
    assert shown - listed == set(), "not in docs/reference/api/: " + ", ".join(sorted(shown - listed))
    assert "pbrl.log.reader" in listed


def test_the_library_top_level_holds_at_most_eight_modules():
    top = sorted(p.stem for p in (ROOT / "pbrl").glob("*.py"))
    assert len(top) <= 8, top


def test_fewer_than_twenty_format_skips():
    skips = sum(
        p.read_text().count("# fmt: skip")
        for d in ("pbrl", "analysis", "pipelines", "tests")
        for p in (ROOT / d).rglob("*.py")
    )
    assert skips < 20


def _private_uses(path: Path) -> list[str]:
    """`from pkg.mod import _name` and `mod._name` where `mod` is a project module this file imported."""
    tree = ast.parse(path.read_text())
    modules, found = set(), []
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module and node.module.split(".")[0] in PROJECT:
            for a in node.names:
                if a.name.startswith("_") and not a.name.startswith("__"):
                    found.append(f"{path.relative_to(ROOT)}:{node.lineno} imports {node.module}.{a.name}")
                modules.add(a.asname or a.name)  # a module or a name: only modules have attributes used below
        elif isinstance(node, ast.Import):
            modules |= {a.asname or a.name for a in node.names if a.name.split(".")[0] in PROJECT}
    for node in ast.walk(tree):
        if (
            isinstance(node, ast.Attribute)
            and isinstance(node.value, ast.Name)
            and node.value.id in modules
            and node.attr.startswith("_")
            and not node.attr.startswith("__")
        ):
            found.append(f"{path.relative_to(ROOT)}:{node.lineno} uses {node.value.id}.{node.attr}")
    return found


PROJECT = {"pbrl", "analysis", "pipelines"}


def test_no_module_uses_another_modules_private_names():
    files = [p for d in PROJECT for p in (ROOT / d).rglob("*.py")]
    found = [line for path in files for line in _private_uses(path)]
    assert not found, "\n".join(found)
