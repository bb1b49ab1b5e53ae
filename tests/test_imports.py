"""The package's modules: each imports on its own, and the internal import graph has no
cycle (the data flows one way: scene -> framework -> space -> forms -> constrained system
-> solver -> results)."""

import ast
import subprocess
import sys
from pathlib import Path

import pytest

from .conftest import script_env

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "ancf_ufl"


def module_names():
    """Dotted names of every module of the package (``__init__`` as the package itself)."""
    out = []
    for f in sorted(PACKAGE.rglob("*.py")):
        parts = list(f.relative_to(ROOT).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out.append(".".join(parts))
    return out


def source_of(name):
    p = ROOT.joinpath(*name.split("."))
    return (p / "__init__.py") if p.is_dir() else p.with_suffix(".py")


def internal_imports(name):
    """The package modules ``name`` imports anywhere in its source (module level or inside
    functions), relative imports resolved."""
    modules = set(module_names())
    is_pkg = source_of(name).name == "__init__.py"
    here = name.split(".") if is_pkg else name.split(".")[:-1]
    found = set()
    for node in ast.walk(ast.parse(source_of(name).read_text())):
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = here[:len(here) - node.level + 1] if node.level else []
            mod = ".".join(base + ([node.module] if node.module else []))
            subs = [f"{mod}.{a.name}" for a in node.names if f"{mod}.{a.name}" in modules]
            # "from pkg import module" imports that module; "from pkg import name" pkg
            targets = subs if len(subs) == len(node.names) else [mod, *subs]
        else:
            continue
        for t in targets:
            # a module's parent packages are imported with it (not an edge back)
            if t in modules and t != name and not name.startswith(t + "."):
                found.add(t)
    return found


# __main__ is the program itself: importing it runs the command line
@pytest.mark.parametrize("name", [m for m in module_names() if not m.endswith(".__main__")])
def test_module_imports_alone(name):
    r = subprocess.run([sys.executable, "-c", f"import {name}"], cwd=ROOT, env=script_env(),
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr


def test_internal_import_graph_is_acyclic():
    graph = {m: internal_imports(m) for m in module_names()}
    state, path = {}, []

    def visit(m):
        state[m] = "open"
        path.append(m)
        for n in sorted(graph[m]):
            if state.get(n) == "open":
                cycle = path[path.index(n):] + [n]
                raise AssertionError("import cycle: " + " -> ".join(cycle))
            if n not in state:
                visit(n)
        path.pop()
        state[m] = "done"

    for m in sorted(graph):
        if m not in state:
            visit(m)
