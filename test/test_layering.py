"""The package's layers (docs/architecture.md): each package imports only the ones below it, and no
module imports another in a circle. (CI also imports every module alone in a fresh interpreter:
.ci/import_each_module.py.)

Read from the sources (every ``import`` and ``from ... import``, the ones inside functions too), so a
lazy import that runs back up is caught as well as a module-level one. Issue 27 wants no circle even
through ``if TYPE_CHECKING:`` imports: today's such circles are listed, each an expected failure
(strict) until it is cut, and no new one may appear; the private names imported across modules
are listed and checked the same way.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "comanip_ros"

#: Lowest first: a package may import the ones before it, never one after it.
LAYERS = ("exceptions", "core", "feasible", "conversion", "pipeline", "bag", "study", "paper", "ros", "cli")
#: The package's generated ROS interfaces (rosidl, a colcon build: ``comanip_ros.msg``, ``comanip_ros.srv``):
#: classes of rclpy's, so only the rclpy shell imports them.
GENERATED = {"msg": "ros", "srv": "ros"}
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


def imports_of(name: str, path: Path, typing: bool = False) -> set[str]:
    """The package's modules (or packages) that ``name`` imports, anywhere in its source (with
    ``typing``, the ``if TYPE_CHECKING:`` imports too)."""
    package = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
    found = set()
    tree = ast.parse(path.read_text(), str(path))
    typing_only = set() if typing else \
        {id(n) for block in ast.walk(tree) if isinstance(block, ast.If) and _is_type_checking(block.test)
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
            if theirs in GENERATED:
                if mine != GENERATED[theirs]:
                    wrong.append(f"{name} imports {target} (generated: only {GENERATED[theirs]}/ may)")
                continue
            if theirs == mine or target not in known and target.rsplit(".", 1)[0] not in known:
                continue
            if not theirs or LAYERS.index(theirs) > LAYERS.index(mine) or frozenset({mine, theirs}) in SIBLINGS:
                wrong.append(f"{name} imports {target}")
    assert not wrong, "imports that run back up the layers:\n" + "\n".join(sorted(wrong))


def import_graph(typing: bool = False) -> dict[str, set[str]]:
    """``{module: the package's modules it imports}`` (with ``typing``, under TYPE_CHECKING too); an
    edge from a module to its own package (``from . import x``) is left out: not a circle."""
    known = modules()
    graph = {}
    for name, path in known.items():
        targets = set()
        for target in imports_of(name, path, typing):
            while target not in known and "." in target:  # `from .x import name`: the module x
                target = target.rsplit(".", 1)[0]
            if target in known and target != name and not name.startswith(target + "."):
                targets.add(target)
        graph[name] = targets
    return graph


def circles(graph: dict[str, set[str]]) -> list[frozenset]:
    """The sets of modules that import each other in a circle (the graph's strongly connected
    components of more than one module; Tarjan's algorithm)."""
    index: dict = {}
    low: dict = {}
    stack: list = []
    found = []

    def visit(node: str) -> None:
        index[node] = low[node] = len(index)
        stack.append(node)
        for nxt in sorted(graph[node]):
            if nxt not in index:
                visit(nxt)
                low[node] = min(low[node], low[nxt])
            elif nxt in stack:
                low[node] = min(low[node], index[nxt])
        if low[node] == index[node]:
            component = set()
            while True:
                member = stack.pop()
                component.add(member)
                if member == node:
                    break
            if len(component) > 1:
                found.append(frozenset(component))

    for name in sorted(graph):
        if name not in index:
            visit(name)
    return found


def test_no_circle_even_under_type_checking():
    """No import circle, ``if TYPE_CHECKING:`` imports and late imports counted (issue 27: main 91a7085
    had four, each closed only by a TYPE_CHECKING import; all are cut)."""
    found = [sorted(c) for c in circles(import_graph(typing=True))]
    assert not found, "import circles (TYPE_CHECKING imports counted):\n" + "\n".join(" <-> ".join(c) for c in found)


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


def private_imports() -> set[tuple[str, str]]:
    """``(module, the module it takes private names from)``: every ``from x import _name`` of the
    package where ``x`` is another of its modules. The compiled kernel ``_zonotope_kernel`` is a module,
    not a name."""
    known = modules()
    found = set()
    for name, path in known.items():
        package = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if not isinstance(node, ast.ImportFrom):
                continue
            if node.level:
                base = package.split(".")[: len(package.split(".")) - (node.level - 1)]
                source = ".".join(base + ([node.module] if node.module else []))
            else:
                source = node.module or ""
            if not source.startswith("comanip_ros"):
                continue
            folder = PACKAGE.parent.joinpath(*source.split("."))
            for alias in node.names:
                module = f"{source}.{alias.name}" in known or any(folder.glob(alias.name + ".*"))  # (a .c / .so)
                if alias.name.startswith("_") and not alias.name.startswith("__") and not module and source != name:
                    found.add((name, source))
    return found


def test_no_private_name_imported_across_modules():
    """No module imports another's private names (issue 27, item 4; the compiled kernel's module aside)."""
    found = sorted(private_imports())
    assert not found, "private names imported from another module:\n" + "\n".join(f"{a} from {b}" for a, b in found)


#: Private attributes read across modules on purpose, each with its reason: the stdlib's and rclpy's
#: (no public accessor; test_pipeline.py and test_node_rclpy_private.py say why).
FOREIGN_PRIVATE_READS = {"_exit": "os._exit: a worker process ends without running the parent's cleanup",
                         "_resource_tracker": "multiprocessing's tracker process, reaped at the node's exit",
                         "_parameter_overrides": "rclpy keeps the overrides it drops only there"}


def _defined_private_names(tree: ast.Module) -> set[str]:
    """The ``_names`` a module defines: its functions, methods, classes' attributes and slots, and what its
    code assigns as ``<anything>._name``."""
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            found.add(node.name)
        elif isinstance(node, ast.Attribute) and isinstance(node.ctx, ast.Store):
            found.add(node.attr)
        elif isinstance(node, ast.Name) and isinstance(node.ctx, ast.Store):
            found.add(node.id)
        elif isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
            found.add(node.target.id)
        elif isinstance(node, ast.Constant) and isinstance(node.value, str) and node.value.isidentifier():
            found.add(node.value)  # __slots__ entries, getattr names
    return {n for n in found if n.startswith("_")}


def test_no_module_reads_private_attributes_another_module_defines():
    """Issue 27: an object's ``_names`` are its own module's; no module of the package reads one that only
    another module defines (``x._name`` where ``_name`` is defined nowhere in the reading module), but for
    :data:`FOREIGN_PRIVATE_READS`, each with its reason."""
    wrong = []
    for name, path in modules().items():
        tree = ast.parse(path.read_text(), str(path))
        own = _defined_private_names(tree)
        for node in ast.walk(tree):
            if isinstance(node, ast.Attribute) and isinstance(node.ctx, ast.Load) and node.attr.startswith("_") \
                    and not node.attr.startswith("__") and node.attr not in own \
                    and node.attr not in FOREIGN_PRIVATE_READS:
                wrong.append(f"{name}:{node.lineno}: {ast.unparse(node)}")
    assert not wrong, "private attributes read from another module's objects:\n" + "\n".join(wrong)
