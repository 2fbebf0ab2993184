"""No import cycle among the modules of `benchmark/` and `algorithms/`.

The graph has an arrow from a module to each project module it imports: `import a.b` points at
`a.b`, `from a.b import c` at `a.b.c` when that is a module and at `a.b` otherwise; relative imports
are resolved. Imports inside functions count: a lazy import that closes a cycle only hides it (the
two modules still need each other). The implicit import of a module's parent packages does not.

Imports under `if TYPE_CHECKING:` never run; they make a graph of their own (every import), which
must be free of cycles too but for the annotation-only arrows `ANNOTATION_ONLY` lists. A cycle is
named module by module, e.g. `a -> b -> a`, each shortest cycle through each of its modules once.
"""

from __future__ import annotations

import ast
from collections.abc import Iterator
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
PACKAGES = ("benchmark", "algorithms")
ANNOTATION_ONLY = {
    ("algorithms.base", "algorithms.skills.model"): "the contract's annotation of the `skills=` "
    "argument; the skill model's config subclasses the contract's `AlgorithmConfig`",
}
"""Arrows of `if TYPE_CHECKING:` imports the second graph leaves out, with why they stay."""

Graph = dict[str, set[str]]


def module_files() -> dict[str, Path]:
    """Each project module by dotted name (a package by its name, from its __init__.py)."""
    modules = {}
    for package in PACKAGES:
        for path in sorted((REPO / package).rglob("*.py")):
            parts = list(path.relative_to(REPO).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts.pop()
            modules[".".join(parts)] = path
    return modules


def _is_type_checking(test: ast.expr) -> bool:
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING"
    )


def imports_in(node: ast.AST, type_checking: bool) -> Iterator[ast.Import | ast.ImportFrom]:
    """Every import statement in `node`: at the top level, in class bodies and in functions; those
    in the body of an `if TYPE_CHECKING:` only with `type_checking` (its `else` always)."""
    if isinstance(node, ast.Import | ast.ImportFrom):
        yield node
    elif isinstance(node, ast.If) and _is_type_checking(node.test) and not type_checking:
        for child in node.orelse:
            yield from imports_in(child, type_checking)
    else:
        for child in ast.iter_child_nodes(node):
            yield from imports_in(child, type_checking)


def imported_modules(
    name: str, path: Path, modules: dict[str, Path], type_checking: bool
) -> set[str]:
    """The project modules that module `name` imports (`imports_in`)."""
    is_package = path.name == "__init__.py"
    found = set()
    for node in imports_in(ast.parse(path.read_text(), str(path)), type_checking):
        if isinstance(node, ast.Import):
            targets = [alias.name for alias in node.names]
        else:
            base = node.module or ""
            if node.level:
                anchor = name.split(".") if is_package else name.split(".")[:-1]
                anchor = anchor[: len(anchor) - (node.level - 1)]
                base = ".".join([*anchor, *([base] if base else [])])
            # `from a import b`, b a module: the arrow is to a.b (a is its parent package)
            submodules = [f"{base}.{alias.name}" for alias in node.names]
            targets = [t for t in submodules if t in modules]
            if len(targets) < len(submodules):
                targets.append(base)
        found.update(t for t in targets if t in modules and t != name)
    return found


def import_graph(type_checking: bool = False) -> Graph:
    """Each project module's arrows (with `type_checking`: also its `if TYPE_CHECKING:` ones)."""
    modules = module_files()
    return {
        name: imported_modules(name, path, modules, type_checking) for name, path in modules.items()
    }


def components(graph: Graph) -> list[set[str]]:
    """The strongly connected components of more than one module (Tarjan's algorithm)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[set[str]] = []

    def visit(node: str) -> None:
        index[node] = low[node] = len(index)
        stack.append(node)
        on_stack.add(node)
        for nxt in sorted(graph[node]):
            if nxt not in index:
                visit(nxt)
                low[node] = min(low[node], low[nxt])
            elif nxt in on_stack:
                low[node] = min(low[node], index[nxt])
        if low[node] == index[node]:
            component = set()
            while True:
                member = stack.pop()
                on_stack.discard(member)
                component.add(member)
                if member == node:
                    break
            if len(component) > 1:
                found.append(component)

    for node in sorted(graph):
        if node not in index:
            visit(node)
    return found


def shortest_cycle(graph: Graph, start: str) -> list[str] | None:
    """A shortest cycle through `start` (breadth-first), `start` first and last; None if none."""
    parents: dict[str, str] = {}
    frontier = [start]
    while frontier:
        following = []
        for node in frontier:
            for nxt in sorted(graph[node]):
                if nxt == start:
                    path = [node]
                    while path[-1] != start:
                        path.append(parents[path[-1]])
                    return [start, *reversed(path[:-1]), start]
                if nxt not in parents:
                    parents[nxt] = node
                    following.append(nxt)
        frontier = following
    return None


def find_cycles(graph: Graph) -> list[list[str]]:
    """The shortest cycle through each module that lies on one, each cycle once (it starts at
    its first module by name), sorted."""
    cycles = set()
    for component in components(graph):
        inside = {node: graph[node] & component for node in component}
        for node in component:
            cycle = shortest_cycle(inside, node)
            assert cycle is not None  # every module of a component lies on a cycle
            first = cycle.index(min(cycle))
            cycles.add((*cycle[first:-1], *cycle[:first], cycle[first]))
    return sorted(list(cycle) for cycle in cycles)


def _named(cycles: list[list[str]]) -> str:
    return "import cycles:\n" + "\n".join(" -> ".join(cycle) for cycle in cycles)


def test_the_graph_sees_the_project() -> None:
    graph = import_graph()
    assert "benchmark.store" in graph and "algorithms.registry" in graph
    assert "benchmark.variants" in graph["benchmark.store"]
    assert "torch" not in graph["algorithms.base"]  # only project modules
    assert "algorithms.skills.model" not in graph["algorithms.base"]  # under TYPE_CHECKING
    assert "algorithms.skills.model" in import_graph(type_checking=True)["algorithms.base"]


def test_find_cycles_names_each_cycle() -> None:
    graph = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"e", "a"}, "e": {"d", "f"}, "f": {"e"}}
    assert find_cycles(graph) == [["a", "b", "c", "a"], ["d", "e", "d"], ["e", "f", "e"]]
    assert find_cycles({"a": {"b"}, "b": set()}) == []


def test_no_import_cycle() -> None:
    cycles = find_cycles(import_graph())
    assert not cycles, _named(cycles)


def test_the_bottom_layer_imports_nothing_of_the_project() -> None:
    graph = import_graph(type_checking=True)
    assert graph["benchmark.files"] == set()
    assert graph["benchmark.artifacts"] == set()  # importing one of its modules imports no other
    artifacts = {name for name in graph if name.startswith("benchmark.artifacts")}
    assert not graph["benchmark.store"] & artifacts  # the results store is below the artifacts


def test_no_import_cycle_with_annotation_imports() -> None:
    graph = import_graph(type_checking=True)
    for source, target in ANNOTATION_ONLY:
        assert target in graph[source], f"{source} no longer imports {target}: drop the entry"
        graph[source].discard(target)
    cycles = find_cycles(graph)
    assert not cycles, _named(cycles)
