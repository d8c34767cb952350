"""The package's import graph follows the layer list of docs/architecture.md: no import circle between modules,
no import from a lower layer to a higher one, every module placed (issue 24)."""
from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = "shell_manipulator_sim"


def layer_list() -> list[list[str]]:
    """Layers, lowest first: the dotted names (below the package; '' is the package itself) of each."""
    text = (ROOT / "docs" / "architecture.md").read_text()
    block = re.search(r"```layers\n(.*?)```", text, re.S)
    assert block, "docs/architecture.md has no ```layers block"
    layers = []
    for line in block.group(1).splitlines():
        fields = line.split()
        if not fields:
            continue
        number, _title, *names = fields
        assert int(number) == len(layers) + 1, f"layers out of order at {line!r}"
        layers.append(["" if n == "(package)" else n for n in names if not n.startswith("(") or n == "(package)"])
    return layers


def module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def type_checking_nodes(tree: ast.AST) -> set[int]:
    skip = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
            for child in node.body:
                skip.update(id(n) for n in ast.walk(child))
    return skip


def bound_names(path: Path) -> set[str]:
    """Names a module binds at its top level (definitions, assignments, imports, and `__all__`: a package
    whose module `__getattr__` resolves them lazily lists them there)."""
    names: set[str] = set()
    for node in ast.parse(path.read_text(), str(path)).body:
        if isinstance(node, ast.Assign) and any(getattr(tgt, "id", "") == "__all__" for tgt in node.targets):
            names.update(ast.literal_eval(node.value))
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            names.add(node.name)
        elif isinstance(node, (ast.Import, ast.ImportFrom)):
            names.update((a.asname or a.name).split(".")[0] for a in node.names)
        elif isinstance(node, (ast.Assign, ast.AnnAssign)):
            targets = node.targets if isinstance(node, ast.Assign) else [node.target]
            names.update(n.id for tgt in targets for n in ast.walk(tgt) if isinstance(n, ast.Name))
    return names


def import_graph() -> dict[str, set[str]]:
    """module -> the project modules it imports (at module level or inside functions). A name imported from a
    package must be one of its modules or bound in its __init__ (a moved module leaves no stale import)."""
    files = {module_name(p): p for p in (ROOT / PACKAGE).rglob("*.py")}
    graph: dict[str, set[str]] = {}
    for name, path in files.items():
        tree = ast.parse(path.read_text(), str(path))
        skip = type_checking_nodes(tree)
        is_package = path.name == "__init__.py"
        targets: set[str] = set()
        for node in ast.walk(tree):
            if id(node) in skip:
                continue
            found: list[str] = []
            if isinstance(node, ast.Import):
                found = [a.name for a in node.names if a.name.split(".")[0] == PACKAGE]
            elif isinstance(node, ast.ImportFrom):
                if node.level:
                    base = name.split(".") if is_package else name.split(".")[:-1]
                    base = base[: len(base) - (node.level - 1)]
                    module = ".".join(base + ([node.module] if node.module else []))
                else:
                    module = node.module or ""
                if module.split(".")[0] == PACKAGE:
                    found = [f"{module}.{a.name}" if f"{module}.{a.name}" in files else module for a in node.names]
                    source = files.get(module)
                    if source is not None and source.name == "__init__.py":
                        missing = [a.name for a in node.names if f"{module}.{a.name}" not in files
                                   and a.name != "*" and a.name not in bound_names(source)]
                        assert not missing, f"{name} imports {missing} from {module}, which has no such module or name"
            for target in found:
                while target not in files and "." in target:
                    target = target.rsplit(".", 1)[0]
                assert target in files, f"{name} imports {target}, which is not a module of the package"
                if target != name:
                    targets.add(target)
        graph[name] = targets
    return graph


def layer_of(module: str, layers: list[list[str]]) -> int | None:
    relative = module.split(".", 1)[1] if "." in module else ""
    best: tuple[int, int] | None = None
    for index, names in enumerate(layers):
        for n in names:
            if relative == n or (n and relative.startswith(n + ".")):
                if best is None or len(n) > best[1]:
                    best = (index + 1, len(n))
    return None if best is None else best[0]


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components of more than one module (Tarjan, iterative)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []
    counter = 0
    for root in sorted(graph):
        if root in index:
            continue
        work = [(root, iter(sorted(graph[root])))]
        index[root] = low[root] = counter
        counter += 1
        stack.append(root)
        on_stack.add(root)
        while work:
            node, children = work[-1]
            child = next(children, None)
            if child is not None:
                if child not in index:
                    index[child] = low[child] = counter
                    counter += 1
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


def test_cycle_finder_finds_a_circle():
    # the checker itself: a planted circle and a planted chain
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert cycles({"a": {"b"}, "b": set()}) == []


def test_no_import_circles():
    assert cycles(import_graph()) == []


def test_every_module_has_a_layer_and_imports_only_down():
    layers = layer_list()
    graph = import_graph()
    unplaced = sorted(m for m in graph if layer_of(m, layers) is None)
    assert not unplaced, f"modules without a layer in docs/architecture.md: {unplaced}"
    upward = sorted(f"{m} (layer {layer_of(m, layers)}) imports {t} (layer {layer_of(t, layers)})"
                    for m, targets in graph.items() for t in targets if layer_of(t, layers) > layer_of(m, layers))
    assert not upward, "imports up the layers:\n" + "\n".join(upward)


def test_layer_check_sees_an_upward_import():
    layers = [["errors"], ["model"]]
    assert layer_of(f"{PACKAGE}.model.system", layers) == 2
    assert layer_of(f"{PACKAGE}.errors", layers) == 1
    assert layer_of(f"{PACKAGE}.nodes.simulator", layers) is None


@pytest.mark.parametrize("limit", [700])
def test_no_source_file_over_the_line_limit(limit):
    long = sorted(f"{p.relative_to(ROOT)}: {n}" for p in (ROOT / PACKAGE).rglob("*.py")
                  if (n := len(p.read_text().splitlines())) > limit)
    assert not long, f"files over {limit} lines (split where a concern splits):\n" + "\n".join(long)
