"""The project's packages import one way: no import cycle among their modules.

Every ``import`` and ``from ... import`` of the source files is read with :mod:`ast`, those inside
functions included (an import deferred into a function still closes a cycle, only later), and the
graph of module -> module edges must have no cycle. ``from pkg import name`` is an edge to the
submodule ``pkg.name`` when there is one, else to the package ``pkg`` (its ``__init__``).
"""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("stiffjax", "sims", "sweeps", "benchmarks")


def modules() -> dict[str, Path]:
    """``{dotted name: file}`` of every module of :data:`PACKAGES` (a package by its __init__)."""
    out = {}
    for pkg in PACKAGES:
        for f in sorted((ROOT / pkg).rglob("*.py")):
            parts = list(f.relative_to(ROOT).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            out[".".join(parts)] = f
    return out


def imports(name: str, path: Path, known: dict) -> set[str]:
    """The project modules that module ``name`` (file ``path``) imports."""
    is_pkg = path.name == "__init__.py"
    here = name if is_pkg else name.rpartition(".")[0]
    out = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names if a.name in known)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = here.split(".")
                base = base[: len(base) - (node.level - 1)]
                src = ".".join(base + ([node.module] if node.module else []))
            else:
                src = node.module or ""
            for a in node.names:
                sub = f"{src}.{a.name}"
                if sub in known:
                    out.add(sub)
                elif src in known:
                    out.add(src)
    out.discard(name)
    return out


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan), each sorted."""
    index, low, stack, on, comps = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                comps.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return comps


def test_cycle_finder_on_a_hand_made_graph():
    g = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}, "e": set()}
    assert cycles(g) == [["a", "b", "c"]]
    assert cycles({"a": {"b"}, "b": set()}) == []


def test_import_reader_resolves_relative_and_deferred_imports(tmp_path):
    src = tmp_path / "m.py"
    src.write_text(
        "from . import common\nfrom .rigs import PLATFORMS\nimport stiffjax as sj\n"
        "def f():\n    from stiffjax.laws import force\n    from sweeps import umbral\n"
    )
    known = {"sweeps", "sweeps.common", "sweeps.rigs", "sweeps.umbral", "stiffjax", "stiffjax.laws"}
    got = imports("sweeps.m", src, known)
    assert got == {"sweeps.common", "sweeps.rigs", "stiffjax", "stiffjax.laws", "sweeps.umbral"}


def test_no_import_cycle_among_the_project_modules():
    known = modules()
    assert {"stiffjax.pipeline", "sweeps.umbral", "benchmarks.run"} <= set(known)
    graph = {name: imports(name, path, known) for name, path in known.items()}
    # a package's __init__ re-exports its own modules: those edges point down, not round
    for name, path in known.items():
        if path.name == "__init__.py":
            graph[name] = {m for m in graph[name] if not m.startswith(name + ".")}
    assert cycles(graph) == []
