"""The package's layers (docs/architecture.md): each package imports only the ones below it, and no
module imports another in a circle. (CI also imports every module alone in a fresh interpreter:
.ci/import_each_module.py.)

Read from the sources (every ``import`` and ``from ... import``, the ones inside functions too), so a
lazy import that runs back up is caught as well as a module-level one.
"""

from __future__ import annotations

import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "comanip_ros"

#: Lowest first: a package may import the ones before it, never one after it.
LAYERS = ("exceptions", "core", "feasible", "conversion", "pipeline", "bag", "study", "paper", "ros", "cli")
#: Packages of one layer's level that must not import each other either.
SIBLINGS = {frozenset({"study", "paper"})}


def modules() -> dict[str, Path]:
    """``{dotted name: file}`` of every module of the package."""
    found = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
        name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        found[name] = path
    return found


def imports_of(name: str, path: Path) -> set[str]:
    """The package's modules (or packages) that ``name`` imports, anywhere in its source."""
    package = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
    found = set()
    tree = ast.parse(path.read_text(), str(path))
    typing_only = {id(n) for block in ast.walk(tree) if isinstance(block, ast.If) and _is_type_checking(block.test)
                   for n in ast.walk(block)}  # `if TYPE_CHECKING:` imports never run
    for node in ast.walk(tree):
        if id(node) in typing_only:
            continue
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - (node.level - 1)]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            targets = [target] + [f"{target}.{a.name}" for a in node.names]
        elif isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        else:
            continue
        found |= {t for t in targets if t == "comanip_ros" or t.startswith("comanip_ros.")}
    return found


def _is_type_checking(test: ast.expr) -> bool:
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or \
        (isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING")


def layer_of(name: str) -> str:
    parts = name.split(".")
    return parts[1] if len(parts) > 1 else ""


def test_each_package_imports_only_the_layers_below_it():
    known = modules()
    wrong = []
    for name, path in known.items():
        mine = layer_of(name)
        if not mine:  # comanip_ros/__init__.py: the public API, re-exported from below
            continue
        assert mine in LAYERS, f"{name}: package '{mine}' is in no layer of LAYERS (docs/architecture.md)"
        for target in imports_of(name, path):
            theirs = layer_of(target)
            if theirs == mine or target not in known and target.rsplit(".", 1)[0] not in known:
                continue
            if not theirs or LAYERS.index(theirs) > LAYERS.index(mine) or frozenset({mine, theirs}) in SIBLINGS:
                wrong.append(f"{name} imports {target}")
    assert not wrong, "imports that run back up the layers:\n" + "\n".join(sorted(wrong))


def test_no_module_imports_another_in_a_circle():
    known = modules()
    graph = {}
    for name, path in known.items():
        targets = set()
        for target in imports_of(name, path):
            while target not in known and "." in target:  # `from .x import name`: the module x
                target = target.rsplit(".", 1)[0]
            if target in known and target != name and not name.startswith(target + "."):
                targets.add(target)
        graph[name] = targets
    # (an edge from a module to its own package, `from . import x`, is left out above: not a circle)
    cycles, state = [], {}

    def visit(node, stack):
        state[node] = "open"
        stack.append(node)
        for nxt in sorted(graph[node]):
            if state.get(nxt) == "open":
                cycles.append(" -> ".join(stack[stack.index(nxt):] + [nxt]))
            elif nxt not in state:
                visit(nxt, stack)
        stack.pop()
        state[node] = "done"

    for name in sorted(graph):
        if name not in state:
            visit(name, [])
    assert not cycles, "import circles:\n" + "\n".join(cycles)
