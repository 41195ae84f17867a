"""The package's shape: no import cycle, no deferred import of its own modules, no import of
another module's private name, no module over 1,000 lines, at most 12 top-level names.

Imports under ``if TYPE_CHECKING:`` are not run, so they are not counted; every other import
is, wherever it stands (a function body included), for a cycle broken by deferring an import
is still a cycle of the design.
"""

from __future__ import annotations

import ast
from collections.abc import Iterator
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1] / "src" / "utpp"
MAX_LINES = 1000
MAX_TOP_LEVEL = 12


def _modules() -> dict[str, Path]:
    found = {}
    for path in ROOT.rglob("*.py"):
        parts = list(path.relative_to(ROOT.parent).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts.pop()
        found[".".join(parts)] = path
    return found


MODULES = _modules()


def _type_checking_nodes(tree: ast.Module) -> set[int]:
    nodes = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
            nodes |= {id(inner) for stmt in node.body for inner in ast.walk(stmt)}
    return nodes


def _imports(name: str) -> Iterator[tuple[ast.Import | ast.ImportFrom, bool, str, list[str]]]:
    """Each run import of module ``name``: the node, whether it is deferred (in a function,
    ``if`` or ``try``, not a statement of the module's body), the module it names, its
    names."""
    path = MODULES[name]
    tree = ast.parse(path.read_text())
    skipped = _type_checking_nodes(tree)
    top = {id(node) for node in tree.body}
    package = name.split(".") if path.name == "__init__.py" else name.split(".")[:-1]
    for node in ast.walk(tree):
        if id(node) in skipped:
            continue
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield node, id(node) not in top, alias.name, []
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                here = package[: len(package) - node.level + 1]
                base = ".".join([*here, *([node.module] if node.module else [])])
            yield node, id(node) not in top, base, [alias.name for alias in node.names]


def _own(target: str) -> str | None:
    """The package's module that an import of ``target`` loads (None: another package's)."""
    while target and target not in MODULES:
        target = target.rpartition(".")[0]
    return target or None


def _graph() -> dict[str, set[str]]:
    graph: dict[str, set[str]] = {name: set() for name in MODULES}
    for name in MODULES:
        for _, _, target, names in _imports(name):
            for each in [target, *(f"{target}.{n}" for n in names)]:
                own = _own(each)
                # a module's own package __init__ runs before it anyway: not an edge
                if own and own != name and not name.startswith(own + "."):
                    graph[name].add(own)
    return graph


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components of more than one module (Tarjan, iterative)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []
    for root in graph:
        if root in index:
            continue
        work = [(root, iter(sorted(graph[root])))]
        index[root] = low[root] = len(index)
        stack.append(root)
        on_stack.add(root)
        while work:
            node, children = work[-1]
            child = next(children, None)
            if child is not None:
                if child not in index:
                    index[child] = low[child] = len(index)
                    stack.append(child)
                    on_stack.add(child)
                    work.append((child, iter(sorted(graph[child]))))
                elif child in on_stack:
                    low[node] = min(low[node], index[child])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[node])
            if low[node] == index[node]:
                component = []
                while True:
                    member = stack.pop()
                    on_stack.discard(member)
                    component.append(member)
                    if member == node:
                        break
                if len(component) > 1:
                    found.append(sorted(component))
    return found


def test_the_cycle_finder_finds_a_cycle() -> None:
    graph = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}, "e": set()}
    assert _cycles(graph) == [["a", "b", "c"]]
    assert _cycles({"a": {"b"}, "b": set()}) == []


def test_no_import_cycle() -> None:
    assert _cycles(_graph()) == []


def test_no_deferred_import_of_the_package_s_own_modules() -> None:
    deferred = []
    for name in MODULES:
        for node, later, target, _ in _imports(name):
            if later and _own(target):
                deferred.append(f"{name}:{node.lineno} {ast.unparse(node)}")
    assert deferred == []


def test_no_import_of_another_module_s_private_name() -> None:
    private = [
        f"{name} imports {target}.{n}"
        for name in MODULES
        for _, _, target, names in _imports(name)
        if target.startswith("utpp") and target != name
        for n in names
        if n.startswith("_") and not n.startswith("__")
    ]
    assert private == []


def test_no_module_over_1000_lines() -> None:
    sizes = {name: len(path.read_text().splitlines()) for name, path in MODULES.items()}
    assert {name: n for name, n in sizes.items() if n > MAX_LINES} == {}


def test_at_most_12_modules_and_packages_at_the_top() -> None:
    top = [
        p.name
        for p in ROOT.iterdir()
        if (p.suffix == ".py" and p.stem != "__init__")
        or (p.is_dir() and (p / "__init__.py").exists())
    ]
    assert len(top) <= MAX_TOP_LEVEL, sorted(top)
