"""Every module of the package says its one concept in its docstring's first line (issue 27: pink's
style, one concept per module), and its loggers are named after modules that exist."""

import ast
import re
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parent.parent / "comanip_ros"
MODULES = sorted(p for p in PACKAGE.rglob("*.py"))


def _name(path: Path) -> str:
    return str(path.relative_to(PACKAGE.parent))


@pytest.mark.parametrize("path", MODULES, ids=_name)
def test_the_module_docstring_says_its_concept(path):
    doc = ast.get_docstring(ast.parse(path.read_text()))
    assert doc, f"{_name(path)} has no module docstring"
    first = doc.strip().splitlines()[0]
    assert len(first.split()) >= 4, f"{_name(path)}: its docstring's first line says too little: {first!r}"


@pytest.mark.parametrize("path", MODULES, ids=_name)
def test_loggers_are_named_after_modules_that_exist(path):
    for name in re.findall(r"getLogger\(\s*[\"']([^\"']+)[\"']", path.read_text()):
        parts = name.split(".")
        if not name.startswith("comanip"):
            continue  # a dependency's logger, quieted or raised (dask's "distributed")
        assert parts[0] == "comanip_ros", f"{_name(path)}: logger {name!r} outside the package's namespace"
        target = PACKAGE.parent.joinpath(*parts)
        assert target.with_suffix(".py").is_file() or (target / "__init__.py").is_file(), \
            f"{_name(path)}: logger {name!r} names no module"
