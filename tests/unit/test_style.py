"""The code is clean under the project's ruff configuration and snakefmt; no long function."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from conftest import ROOT

BIN = Path(sys.executable).parent


@pytest.mark.parametrize(
    "cmd",
    [
        ["ruff", "check", "--no-cache", "."],
        ["ruff", "format", "--check", "--no-cache", "."],
        ["snakefmt", "--check", "Snakefile", "workflow/rules"],
    ],
)
def test_clean(cmd):
    tool = BIN / cmd[0]
    if not tool.exists():
        pytest.skip(f"{cmd[0]} is not installed (it is in the [test] extras)")
    res = subprocess.run([str(tool), *cmd[1:]], cwd=ROOT, capture_output=True, text=True)
    assert res.returncode == 0, res.stdout + res.stderr


def _package_imports() -> dict[str, set[str]]:
    """Each module of the package -> the package's modules it imports (at any depth of its code)."""
    import ast

    src = ROOT / "src"
    modules = {}
    for p in (src / "tropobound").rglob("*.py"):
        name = ".".join(p.relative_to(src).with_suffix("").parts).removesuffix(".__init__")
        modules[name] = p
    graph = {}
    for name, p in modules.items():
        deps = set()
        for node in ast.walk(ast.parse(p.read_text())):
            if isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                deps |= {node.module} | {f"{node.module}.{a.name}" for a in node.names}
            elif isinstance(node, ast.Import):
                deps |= {a.name for a in node.names}
        graph[name] = {d for d in deps if d in modules and d != name and not name.startswith(d + ".")}
    return graph


def test_the_package_has_no_import_circle_and_no_stage_imports_the_reports():
    """A topological order of the package's modules exists (imports inside functions count too), and the
    data flow runs one way: io, spectral, segmentation, noise and stages never import the report package."""
    from graphlib import CycleError, TopologicalSorter

    graph = _package_imports()
    assert len(graph) > 40 and "tropobound.spectral.acf" in graph["tropobound.io.residuals"]
    try:
        tuple(TopologicalSorter(graph).static_order())
    except CycleError as exc:
        pytest.fail(f"import circle: {' -> '.join(exc.args[1])}")
    with pytest.raises(CycleError):  # the circle there was (acf importing io.residuals back) would be found
        tuple(TopologicalSorter(graph | {"tropobound.spectral.acf": {"tropobound.io.residuals"}}).static_order())
    upstream = ("io", "spectral", "segmentation", "noise", "stages", "synthetic")
    leaks = {
        (m, d)
        for m, deps in graph.items()
        for d in deps
        if m.split(".")[1:2] and m.split(".")[1] in upstream and d.startswith("tropobound.report")
    }
    assert not leaks, sorted(leaks)


#: Longest function, in lines with its docstring: a reader sees it at once (issue 27).
MAX_FUNCTION_LINES = 80


def test_no_function_is_longer_than_a_screen():
    import ast

    long = []
    for p in sorted((ROOT / "src" / "tropobound").rglob("*.py")) + sorted((ROOT / "workflow" / "scripts").glob("*.py")):
        for node in ast.walk(ast.parse(p.read_text())):
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                n = node.end_lineno - node.lineno + 1
                if n > MAX_FUNCTION_LINES:
                    long.append(f"{p.relative_to(ROOT)}:{node.lineno} {node.name} ({n} lines)")
    assert not long, f"longer than {MAX_FUNCTION_LINES} lines: " + "; ".join(long)
