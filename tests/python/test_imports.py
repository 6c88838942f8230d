"""The harness's import arrows go one way: no module of razorlab imports, even indirectly, itself.

Why a test: a circle (figures imported plots/*, which imported figures back) works only as long
as nobody reorders an import, and it hides which module is the foundation. The graph is read
from the source with ast, so it needs no matplotlib and sees imports inside functions and the
importlib.import_module calls that pick a plots module by name too.
"""

from __future__ import annotations

import ast
from pathlib import Path

PACKAGE_DIR = Path(__file__).resolve().parents[2] / "scripts" / "razorlab"


def module_names(package_dir: Path) -> dict[str, Path]:
    """Every module of the package by dotted name (a package is named by its __init__)."""
    root = package_dir.name
    names = {}
    for path in sorted(package_dir.rglob("*.py")):
        parts = path.relative_to(package_dir).with_suffix("").parts
        if parts[-1] == "__init__":
            parts = parts[:-1]
        names[".".join((root, *parts))] = path
    return names


def _base(module: str, is_package: bool, level: int) -> str:
    """The package a relative import of `level` dots starts from."""
    parts = module.split(".")
    keep = len(parts) - level + (1 if is_package else 0)
    return ".".join(parts[:keep])


def _targets(name: str, known: dict[str, Path]) -> set[str]:
    """The known modules an imported name means: itself, or the package it lives in."""
    while name and name not in known:
        name = name.rpartition(".")[0]
    return {name} if name else set()


def _dynamic_prefix(call: ast.Call) -> str | None:
    """The module name (or its constant prefix) given to importlib.import_module, if any."""
    func = call.func
    if not (isinstance(func, ast.Attribute) and func.attr == "import_module") or not call.args:
        return None
    arg = call.args[0]
    if isinstance(arg, ast.Constant) and isinstance(arg.value, str):
        return arg.value
    if isinstance(arg, ast.JoinedStr) and arg.values and isinstance(arg.values[0], ast.Constant):
        return arg.values[0].value + "*"  # f"razorlab.plots.{name}": any module under it
    return None


def imports_of(module: str, path: Path, known: dict[str, Path]) -> set[str]:
    """The package's own modules that one module imports (anywhere in its body)."""
    is_package = path.name == "__init__.py"
    found: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            for alias in node.names:
                found |= _targets(alias.name, known)
        elif isinstance(node, ast.ImportFrom):
            base = _base(module, is_package, node.level) if node.level else ""
            source = ".".join(p for p in (base, node.module or "") if p)
            for alias in node.names:  # `from . import analysis` names a module, not an attribute
                found |= _targets(f"{source}.{alias.name}", known) or _targets(source, known)
        elif isinstance(node, ast.Call) and (prefix := _dynamic_prefix(node)) is not None:
            if prefix.endswith("*"):
                found |= {m for m in known if m.startswith(prefix[:-1])}
            else:
                found |= _targets(prefix, known)
    return found - {module}


def import_graph(package_dir: Path) -> dict[str, set[str]]:
    """Module -> the package's modules it imports."""
    known = module_names(package_dir)
    return {m: imports_of(m, p, known) for m, p in known.items()}


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One import circle as [a, b, ..., a], or None when the graph has none (depth-first)."""
    state: dict[str, str] = {}  # "open" while on the current path, "done" after
    path: list[str] = []

    def visit(node: str) -> list[str] | None:
        state[node] = "open"
        path.append(node)
        for nxt in sorted(graph.get(node, ())):
            if state.get(nxt) == "open":
                return path[path.index(nxt):] + [nxt]
            if nxt not in state and (cycle := visit(nxt)):
                return cycle
        path.pop()
        state[node] = "done"
        return None

    for start in sorted(graph):
        if start not in state and (cycle := visit(start)):
            return cycle
    return None


def test_razorlab_has_no_import_cycle():
    graph = import_graph(PACKAGE_DIR)
    assert "razorlab.plots.generic" in graph["razorlab.figures"], "the graph lost figures' dynamic import"
    cycle = find_cycle(graph)
    assert cycle is None, "import cycle in razorlab: " + " -> ".join(cycle)


def test_the_check_finds_the_old_circle_of_figures_and_plots(tmp_path):
    """The shape razorlab had: figures picks plots.<name> by importlib, plots import figures."""
    pkg = tmp_path / "razorlab"
    (pkg / "plots").mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "analysis.py").write_text("")
    (pkg / "figures.py").write_text(
        "import importlib\nfrom . import analysis\n"
        "def plot_module(name):\n    return importlib.import_module(f'razorlab.plots.{name}')\n")
    (pkg / "plots" / "__init__.py").write_text("")
    (pkg / "plots" / "generic.py").write_text("from .. import analysis\nfrom ..figures import save\n")
    cycle = find_cycle(import_graph(pkg))
    assert cycle is not None and {"razorlab.figures", "razorlab.plots.generic"} <= set(cycle), cycle
