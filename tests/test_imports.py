"""The map of sgbench's imports has no circle: every arrow between two modules runs one way.

Every ``import`` and ``from ... import`` of the package's own modules counts, at module level and
inside functions alike (an import deferred into a function is still an arrow: it only hides the
circle until that function runs). An arrow from a module to a package that holds it does not
count: Python imports the package first whatever the module says, so a registry's package that
imports its built-ins (``sgbench.agents`` -> ``sgbench.agents.oracle``) and the built-ins that
register themselves with it make no circle.
"""

from __future__ import annotations

import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "sgbench"


def _modules() -> dict[str, Path]:
    out = {}
    for path in PACKAGE.rglob("*.py"):
        parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = path
    return out


def import_map() -> dict[str, set[str]]:
    """{module: the sgbench modules it imports}, from the source (nothing is imported)."""
    modules = _modules()

    def known(name: str | None) -> str | None:
        while name and name not in modules:
            name = name.rpartition(".")[0]
        return name or None

    arrows: dict[str, set[str]] = {}
    for module, path in modules.items():
        package = module if path.name == "__init__.py" else module.rpartition(".")[0]
        targets = set()
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Import):
                targets |= {known(alias.name) for alias in node.names}
            elif isinstance(node, ast.ImportFrom):
                base = node.module
                if node.level:
                    parts = package.split(".")
                    parts = parts[: len(parts) - (node.level - 1)]
                    base = ".".join(parts + ([node.module] if node.module else []))
                targets.add(known(base))
                targets |= {f"{base}.{alias.name}" for alias in node.names if f"{base}.{alias.name}" in modules}
        arrows[module] = {t for t in targets if t and t != module and not module.startswith(t + ".")}
    return arrows


def find_circle(arrows: dict[str, set[str]]) -> list[str] | None:
    """One circle of ``arrows`` (``[a, b, ..., a]``), or None."""
    state: dict[str, int] = {}  # 1: on the path, 2: done
    path: list[str] = []

    def visit(node: str) -> list[str] | None:
        state[node] = 1
        path.append(node)
        for nxt in sorted(arrows.get(node, ())):
            if state.get(nxt) == 1:
                return path[path.index(nxt):] + [nxt]
            if nxt not in state:
                found = visit(nxt)
                if found:
                    return found
        path.pop()
        state[node] = 2
        return None

    for start in sorted(arrows):
        if start not in state:
            found = visit(start)
            if found:
                return found
    return None


def test_the_map_reads_the_arrows_it_should():
    arrows = import_map()
    assert "sgbench.sim.registration" in arrows["sgbench"]  # module level
    assert "sgbench.runner" in arrows["sgbench.video"]  # inside a function
    assert "sgbench.registry" in arrows["sgbench.agents"]  # a package's own imports (its built-ins are lazy)
    assert "sgbench.agents" not in arrows["sgbench.agents.oracle"]  # the package that holds it: not an arrow
    assert find_circle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert find_circle({"a": {"b"}, "b": set()}) is None


def test_no_import_circles_in_sgbench():
    circle = find_circle(import_map())
    assert circle is None, "import circle: " + " -> ".join(circle)


def test_the_agent_registry_does_not_import_training():
    arrows = import_map()
    reached, todo = set(), ["sgbench.agents"]
    while todo:
        module = todo.pop()
        if module not in reached:
            reached.add(module)
            todo += sorted(arrows[module])
    assert not {m for m in reached if m.startswith("sgbench.training")}
