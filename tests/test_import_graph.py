"""No import cycle in the project: every module of the four packages imports, and the graph of their imports has no
cycle.

The graph (:func:`import_graph`) is read with :mod:`ast`: an edge for each ``import`` / ``from … import`` of a
project module, at any depth of the file (a function-level import that breaks a cycle at run time is still a cycle
of the design). ``from pkg import name`` is an edge to ``pkg.name`` when that is a module, else to ``pkg``.
"""

from __future__ import annotations

import ast
import importlib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ("nnsph", "gencase", "solver", "postprocess")


def module_files() -> dict[str, Path]:
    mods = {}
    for pkg in PACKAGES:
        for f in sorted((ROOT / pkg).rglob("*.py")):
            parts = list(f.relative_to(ROOT).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            mods[".".join(parts)] = f
    return mods


def import_graph(mods: dict[str, Path]) -> dict[str, set[str]]:
    """{module: the project modules it imports} (module docstring)."""
    graph = {}
    for name, f in mods.items():
        base = name.split(".") if f.name == "__init__.py" else name.split(".")[:-1]
        deps = set()
        for node in ast.walk(ast.parse(f.read_text(encoding="utf-8"), str(f))):
            if isinstance(node, ast.Import):
                deps.update(a.name for a in node.names if a.name in mods)
            elif isinstance(node, ast.ImportFrom):
                if node.level:
                    src = ".".join(base[: len(base) - node.level + 1] + ([node.module] if node.module else []))
                else:
                    src = node.module or ""
                for a in node.names:
                    if f"{src}.{a.name}" in mods:
                        deps.add(f"{src}.{a.name}")
                    elif src in mods:
                        deps.add(src)
        deps.discard(name)
        graph[name] = deps
    return graph


def find_cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The cycles a depth-first search meets (each as [m0, m1, …, m0]); [] for an acyclic graph."""
    cycles, state, stack = [], {}, []

    def visit(u):
        state[u] = 1
        stack.append(u)
        for v in sorted(graph[u]):
            if state.get(v) == 1:
                cycles.append(stack[stack.index(v):] + [v])
            elif v not in state:
                visit(v)
        stack.pop()
        state[u] = 2

    for m in sorted(graph):
        if m not in state:
            visit(m)
    return cycles


def test_find_cycles_sees_a_cycle_and_a_chain():
    assert find_cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == [["a", "b", "c", "a"]]
    assert find_cycles({"a": {"b"}, "b": {"c"}, "c": set()}) == []


def test_import_graph_resolves_relative_and_submodule_imports(tmp_path):
    pkg = tmp_path / "pk"
    (pkg / "sub").mkdir(parents=True)
    (pkg / "__init__.py").write_text("from . import a\n")
    (pkg / "a.py").write_text("def f():\n    from .sub import b\n")
    (pkg / "sub" / "__init__.py").write_text("")
    (pkg / "sub" / "b.py").write_text("from ..a import f\nimport pk.sub\n")
    mods = {"pk": pkg / "__init__.py", "pk.a": pkg / "a.py", "pk.sub": pkg / "sub" / "__init__.py",
            "pk.sub.b": pkg / "sub" / "b.py"}
    g = import_graph(mods)
    assert g == {"pk": {"pk.a"}, "pk.a": {"pk.sub.b"}, "pk.sub": set(), "pk.sub.b": {"pk.a", "pk.sub"}}
    assert find_cycles(g) == [["pk.a", "pk.sub.b", "pk.a"]]


def test_no_import_cycle_in_the_project():
    mods = module_files()
    assert len(mods) > 40
    cycles = find_cycles(import_graph(mods))
    assert not cycles, "import cycles: " + "; ".join(" -> ".join(c) for c in cycles)



@pytest.mark.parametrize("name", sorted(m for m in module_files() if not m.endswith(".__main__")))
def test_every_module_imports(name):
    """Every module imports on its own (``__main__`` modules run their CLI when imported: left out)."""
    importlib.import_module(name)
