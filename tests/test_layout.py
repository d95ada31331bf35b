"""The layout shows the design: imports flow one way, with no cycle anywhere.

Every import in ``sim/``, ``evolution/`` and ``app/`` is read from the source (function-level
imports included, since a lazy import is still a dependency), resolved to a module of the
project, and the graph of modules — and the graph of their packages — must have no cycle.
"""

from __future__ import annotations

import ast
from pathlib import Path
from support import REPO

ROOTS = ("sim", "evolution", "app")


def _modules() -> dict[str, Path]:
    out = {}
    for root in ROOTS:
        for path in (REPO / root).rglob("*.py"):
            rel = path.relative_to(REPO).with_suffix("")
            parts = list(rel.parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            out[".".join(parts)] = path
    return out


def _resolve(name: str, modules: dict[str, Path]) -> str | None:
    """The project module an imported name lives in (the longest known prefix)."""
    parts = name.split(".")
    for k in range(len(parts), 0, -1):
        cand = ".".join(parts[:k])
        if cand in modules:
            return cand
    return None


def import_graph() -> dict[str, set[str]]:
    modules = _modules()
    graph: dict[str, set[str]] = {m: set() for m in modules}
    for mod, path in modules.items():
        is_pkg = path.name == "__init__.py"
        package = mod if is_pkg else mod.rpartition(".")[0]
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            names: list[str] = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                if node.level:
                    base = package.split(".")
                    base = base[: len(base) - (node.level - 1)]
                    stem = ".".join(base + ([node.module] if node.module else []))
                else:
                    stem = node.module or ""
                names = [f"{stem}.{a.name}" for a in node.names] + [stem]
            for n in names:
                target = _resolve(n, modules)
                # importing a package's own submodule from its __init__ is not a dependency on itself
                if target is not None and target != mod and not mod.startswith(target + "."):
                    graph[mod].add(target)
    return graph


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One cycle of the graph as a list of nodes (first = last), or None."""
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(n: str) -> list[str] | None:
        state[n] = 1
        stack.append(n)
        for m in sorted(graph.get(n, ())):
            if state.get(m) == 1:
                return stack[stack.index(m):] + [m]
            if m not in state:
                found = visit(m)
                if found:
                    return found
        stack.pop()
        state[n] = 2
        return None

    for n in sorted(graph):
        if n not in state:
            found = visit(n)
            if found:
                return found
    return None


def package_graph(graph: dict[str, set[str]]) -> dict[str, set[str]]:
    """Modules collapsed into their packages (``app.lab.service`` → ``app.lab``)."""
    modules = _modules()

    def pkg(m: str) -> str:
        return m if modules[m].name == "__init__.py" else m.rpartition(".")[0]

    out: dict[str, set[str]] = {}
    for m, deps in graph.items():
        p = pkg(m)
        out.setdefault(p, set())
        for d in deps:
            q = pkg(d)
            if q != p and not p.startswith(q + ".") and not q.startswith(p + "."):
                out[p].add(q)
    return out


def test_the_finder_finds_a_cycle():
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert find_cycle({"a": {"b"}, "b": set(), "c": {"a", "b"}}) is None


def test_the_graph_sees_lazy_and_relative_imports():
    g = import_graph()
    assert "app.runs.store" in g["app.runs.runner"]  # from .store import Store
    assert "evolution.evaluation.ray" in g["evolution.evaluation.factory"]  # a function-level import
    assert "sim.parser" in g["evolution.evaluation.episode"]


def test_no_import_cycle_between_modules():
    cycle = find_cycle(import_graph())
    assert cycle is None, "import cycle: " + " -> ".join(cycle)


def test_no_import_cycle_between_packages():
    cycle = find_cycle(package_graph(import_graph()))
    assert cycle is None, "package cycle: " + " -> ".join(cycle)


def test_lower_layers_know_nothing_of_higher_ones():
    """sim/ knows nothing of evolution/ or app/; evolution/ nothing of app/; the headless
    runs nothing of the lab or the UIs."""
    g = import_graph()
    for mod, deps in g.items():
        for d in deps:
            if mod.startswith("sim"):
                assert d.startswith("sim"), f"{mod} imports {d}"
            if mod.startswith("evolution"):
                assert not d.startswith("app"), f"{mod} imports {d}"
            if mod.startswith("app.runs"):
                assert not d.startswith(("app.lab", "app.web", "app.viewer", "app.cli")), f"{mod} imports {d}"
            if mod.startswith("app.lab"):
                assert not d.startswith(("app.web", "app.viewer", "app.cli")), f"{mod} imports {d}"
            if mod.startswith(("app.web", "app.viewer")):
                assert not d.startswith("app.cli"), f"{mod} imports {d}"


def test_the_uis_reach_below_only_through_the_lab():
    """app.web and app.viewer import nothing of app but app.lab (and themselves): no reaching
    into the store or the runner, and neither UI into the other."""
    g = import_graph()
    for ui in ("app.web", "app.viewer"):
        for mod, deps in g.items():
            if mod == ui or mod.startswith(ui + "."):
                for d in deps:
                    if d == "app" or d.startswith("app."):
                        assert d.startswith((ui, "app.lab")), f"{mod} imports {d}"


def test_only_serve_wires_the_lab_the_web_and_the_viewer_together():
    g = import_graph()
    wiring = [m for m, deps in g.items()
              if {"app.web", "app.viewer"} <= {".".join(d.split(".")[:2]) for d in deps}]
    assert wiring == ["app.cli.serve"], wiring


def test_the_readme_layout_table_has_one_line_per_module():
    import re

    text = (REPO / "README.md").read_text(encoding="utf-8")
    listed = re.findall(r"^\| `((?:sim|evolution|app)/[\w/]+\.py)` \|", text, flags=re.M)
    assert len(listed) == len(set(listed)), "a module is listed twice"
    files = {str(p.relative_to(REPO)) for root in ROOTS for p in (REPO / root).rglob("*.py")}
    assert set(listed) <= files, f"listed but missing: {sorted(set(listed) - files)}"
    modules = {f for f in files if not f.endswith("__init__.py") and not f.endswith("__main__.py")}
    assert modules <= set(listed), f"not in the README's layout table: {sorted(modules - set(listed))}"
