"""The fast loop (`python -m pytest -m "not slow"`) still reaches every module of pbrl and analysis:
each is imported here, and each is imported, directly or through the modules it is imported by, by a
test file with at least one test not marked slow (or run by name as `python -m <module>` there)."""

from __future__ import annotations

import ast
import importlib
from functools import cache
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("pbrl", "analysis")


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


@cache
def modules() -> dict[str, Path]:
    found = {_module_name(p): p for pkg in PACKAGES for p in (ROOT / pkg).rglob("*.py")}
    return {name: path for name, path in found.items() if not name.endswith("__main__")}


def _imports(tree: ast.AST, known) -> set[str]:
    """The known modules an AST imports (anywhere in it: lazy imports count), and their packages."""
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names |= {node.module, *(f"{node.module}.{a.name}" for a in node.names)}
    parents = {".".join(n.split(".")[:i]) for n in names for i in range(1, n.count(".") + 1)}
    return (names | parents) & set(known)


def _mentions(tree: ast.AST, known) -> set[str]:
    """Known modules a string of the file names whole (`[sys.executable, "-m", "analysis.stuck"]`)."""
    words = {
        w
        for node in ast.walk(tree)
        if isinstance(node, ast.Constant) and isinstance(node.value, str)
        for w in node.value.replace("'", " ").replace('"', " ").split()
    }
    return words & set(known)


def _closure(start: set[str], graph: dict[str, set[str]]) -> set[str]:
    seen, stack = set(), list(start)
    while stack:
        name = stack.pop()
        if name not in seen:
            seen.add(name)
            stack.extend(graph.get(name, ()))
    return seen


def _is_slow(node) -> bool:
    return any("slow" in ast.unparse(d) for d in node.decorator_list)


def _has_fast_test(tree: ast.Module) -> bool:
    marked = any(
        isinstance(n, ast.Assign)
        and any(getattr(t, "id", "") == "pytestmark" for t in n.targets)
        and "slow" in ast.unparse(n.value)
        for n in tree.body
    )
    functions = [n for n in ast.walk(tree) if isinstance(n, ast.FunctionDef | ast.AsyncFunctionDef)]
    return not marked and any(f.name.startswith("test") and not _is_slow(f) for f in functions)


def test_every_module_imports():
    for name in modules():
        importlib.import_module(name)


def test_every_module_is_reached_by_a_fast_test_file():
    known = modules()
    graph = {name: _imports(ast.parse(path.read_text()), known) for name, path in known.items()}
    reached: set[str] = set()
    for test_file in ROOT.glob("tests/**/test_*.py"):
        tree = ast.parse(test_file.read_text())
        if _has_fast_test(tree):
            reached |= _closure(_imports(tree, known) | _mentions(tree, known), graph)
    assert set(known) - reached == set(), sorted(set(known) - reached)


def test_the_check_sees_a_slow_file_as_slow():
    fast = ast.parse("import pytest\n\ndef test_a():\n    pass\n")
    slow = ast.parse("import pytest\n\n@pytest.mark.slow\ndef test_a():\n    pass\n")
    module_slow = ast.parse("import pytest\npytestmark = pytest.mark.slow\n\ndef test_a():\n    pass\n")
    assert _has_fast_test(fast) and not _has_fast_test(slow) and not _has_fast_test(module_slow)
