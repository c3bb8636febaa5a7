"""The linter (ruff) and the type checker (mypy) find nothing in comanip_ros/ (issue 27), with the rule
sets of pyproject.toml. Both are in the test extras (setup.py), so CI runs them; where one is not
installed its tests skip, saying so.
"""

from __future__ import annotations

import ast
import importlib.util
import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / "pyproject.toml"

def _installed(module: str) -> bool:
    return importlib.util.find_spec(module) is not None


def _run(args: list[str]) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", *args], cwd=ROOT, capture_output=True, text=True, timeout=600)


_found: dict[str, dict[str, list[str]]] = {}


def ruff_findings() -> dict[str, list[str]]:
    """``{file: ["line:column code message", ...]}`` of ``ruff check comanip_ros`` (pyproject.toml's rules)."""
    if "ruff" not in _found:
        done = _run(["ruff", "check", "--config", str(CONFIG), "--output-format", "json", "--no-cache",
                     "comanip_ros"])
        assert done.returncode in (0, 1), f"ruff failed to run:\n{done.stderr}"
        findings: dict[str, list[str]] = {}
        for item in json.loads(done.stdout):
            path = Path(item["filename"]).resolve().relative_to(ROOT).as_posix()
            where = item["location"]
            findings.setdefault(path, []).append(f"{where['row']}:{where['column']} {item['code']} {item['message']}")
        _found["ruff"] = findings
    return _found["ruff"]


def mypy_findings(cache: Path) -> dict[str, list[str]]:
    """``{file: ["line: error: message [code]", ...]}`` of mypy on comanip_ros (pyproject.toml's options)."""
    if "mypy" not in _found:
        done = _run(["mypy", "--config-file", str(CONFIG), "--cache-dir", str(cache), "--no-error-summary",
                     "--no-pretty", "--hide-error-context", "comanip_ros"])
        assert done.returncode in (0, 1), f"mypy failed to run:\n{done.stdout}\n{done.stderr}"
        findings: dict[str, list[str]] = {}
        for line in done.stdout.splitlines():
            match = re.match(r"(.+?\.pyi?):(\d+): error: (.*)", line)
            if match:
                path = Path(match[1]).as_posix()
                findings.setdefault(path, []).append(f"{match[2]}: {match[3]}")
        assert findings or done.returncode == 0, f"mypy's output not understood:\n{done.stdout}"
        _found["mypy"] = findings
    return _found["mypy"]


@pytest.fixture(scope="module")
def findings(tmp_path_factory) -> dict[str, list[str]]:
    """Every finding of both tools, by file. Both or none: with one alone, a module whose findings are
    the other's would pass as clean."""
    missing = [tool for tool in ("ruff", "mypy") if not _installed(tool)]
    if missing:
        pytest.skip(f"{' and '.join(missing)} not installed (pip install -e '.[test]' installs both)")
    merged: dict[str, list[str]] = {}
    for path, lines in ruff_findings().items():
        merged.setdefault(path, []).extend(f"ruff {line}" for line in lines)
    for path, lines in mypy_findings(tmp_path_factory.mktemp("mypy-cache")).items():
        merged.setdefault(path, []).extend(f"mypy {line}" for line in lines)
    return merged


def test_no_finding_in_the_package(findings):
    assert not findings, "findings of ruff or mypy (pyproject.toml's rules):\n" + "\n".join(
        f"{path}:{line}" for path, lines in sorted(findings.items()) for line in lines)


#: The feasible set's kinds as text (core/feasible_set.py's FeasibleSet values).
_KINDS = {"none", "torque", "friction"}


def _kind_compares(folder: Path) -> list[str]:
    """``file:line`` of every comparison (``==``, ``!=``, ``in``) with a kind's text in ``folder``."""
    found = []
    for path in sorted(folder.rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if not isinstance(node, ast.Compare):
                continue
            operands = [node.left, *node.comparators]
            texts = [n.value for o in operands for n in ast.walk(o) if isinstance(n, ast.Constant)]
            if any(isinstance(v, str) and v in _KINDS for v in texts):
                found.append(f"{path.relative_to(ROOT)}:{node.lineno}: {ast.unparse(node)}")
    return found


@pytest.mark.parametrize("package", ["core", "feasible", "conversion", "pipeline", "bag", "study", "paper", "ros", "cli"])
def test_the_feasible_set_kind_is_compared_as_the_enum(package):
    """Issue 27: the kind of the feasible set is a ``FeasibleSet``; no package compares it as text."""
    found = _kind_compares(ROOT / "comanip_ros" / package)
    assert not found, "the feasible set's kind compared as text (use FeasibleSet):\n" + "\n".join(found)
