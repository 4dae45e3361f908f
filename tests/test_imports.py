"""No import cycles in stlc, lazy ones included.

Every module's syntax tree is searched for import statements wherever they are (module level,
inside functions, under ``if TYPE_CHECKING``) and for string constants that name a stlc module
(``importlib.import_module`` tables such as the backends'); an edge A -> B means A imports B.
Implicit imports of parent packages are not edges (Python runs a package's ``__init__`` before
its submodules by design). The graph must have no strongly connected component of two or more
modules."""

from __future__ import annotations

import ast
from pathlib import Path

import stlc

ROOT = Path(stlc.__file__).resolve().parent


def _modules() -> dict[str, Path]:
    out = {}
    for path in sorted(ROOT.rglob("*.py")):
        parts = list(path.relative_to(ROOT.parent).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts.pop()
        out[".".join(parts)] = path
    return out


def _resolve(name: str, modules: dict[str, Path]) -> str | None:
    """The stlc module an imported name lives in (its longest prefix that is a module)."""
    parts = name.split(".")
    for i in range(len(parts), 0, -1):
        if ".".join(parts[:i]) in modules:
            return ".".join(parts[:i])
    return None


def import_graph() -> dict[str, set[str]]:
    modules = _modules()
    graph = {}
    for name, path in modules.items():
        package = name if path.name == "__init__.py" else name.rpartition(".")[0]
        targets = set()
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Import):
                targets |= {_resolve(a.name, modules) for a in node.names}
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:
                    up = package.split(".")[: len(package.split(".")) - node.level + 1]
                    base = ".".join([*up, base] if base else up)
                targets |= {_resolve(f"{base}.{a.name}", modules) for a in node.names}
            elif isinstance(node, ast.Constant) and node.value in modules:
                targets.add(node.value)
        graph[name] = {t for t in targets if t is not None and t != name}
    return graph


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of two or more nodes (Tarjan, iterative)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    out = []
    for root in graph:
        if root in index:
            continue
        work = [(root, iter(sorted(graph[root])))]
        index[root] = low[root] = len(index)
        stack.append(root)
        on_stack.add(root)
        while work:
            v, children = work[-1]
            w = next(children, None)
            if w is not None:
                if w not in index:
                    index[w] = low[w] = len(index)
                    stack.append(w)
                    on_stack.add(w)
                    work.append((w, iter(sorted(graph[w]))))
                elif w in on_stack:
                    low[v] = min(low[v], index[w])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[v])
            if low[v] == index[v]:
                component = []
                while True:
                    w = stack.pop()
                    on_stack.discard(w)
                    component.append(w)
                    if w == v:
                        break
                if len(component) > 1:
                    out.append(sorted(component))
    return out


def test_the_cycle_finder_finds_cycles():
    graph = {"a": {"b"}, "b": {"c"}, "c": {"a", "d"}, "d": set(), "e": {"e2"}, "e2": {"e"}}
    assert sorted(cycles(graph)) == [["a", "b", "c"], ["e", "e2"]]
    assert cycles({"a": {"b"}, "b": set()}) == []


def test_the_graph_sees_lazy_and_table_imports():
    graph = import_graph()
    assert "stlc.loco.mpc" in graph["stlc.sim.planners"]  # an import inside a function
    assert "stlc.loco.mpc_smooth" in graph["stlc.loco.mpc"]  # a module named in a table


def test_no_import_cycles():
    graph = import_graph()
    found = cycles(graph)
    detail = "; ".join(
        " <-> ".join(c) + " (" + ", ".join(f"{a} -> {b}" for a in c for b in sorted(graph[a])
                                          if b in c) + ")"
        for c in found
    )
    assert not found, f"import cycles: {detail}"


def test_the_collision_model_does_not_import_the_simulator():
    graph = import_graph()
    for name in ("stlc.loco.collision", "stlc.loco.collision.model"):
        assert not {t for t in graph[name] if t.startswith("stlc.sim")}, graph[name]
