"""The README and docs/*.md run as written (issue 21).

- ``examples/api_quickstart.py`` runs (a subprocess of this Python), exits 0 and prints the lines
  docs/python-api.md shows, with the same numbers (to 1 %);
- every ```python block of README.md and docs/*.md runs, each in a fresh namespace, from the
  repository's folder. A block is left out only when the paragraph just before it starts with
  "Not run by the tests:" and says why (a reason the reader sees too, e.g. it needs ROS 2);
- every ``comanip ...`` (or ``ros2 run comanip_ros comanip ...``) command line of their ```bash blocks
  parses with the command line's own parser (``comanip_ros.cli.main.build_parser``), nothing run, and
  the repository's files it names (``config/...``, ``examples/...``) exist;
- every relative link (and image) points at a file of the repository that exists, and an anchor at a
  heading of that page.
"""

from __future__ import annotations

import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
QUICKSTART = ROOT / "examples" / "api_quickstart.py"
SKIP_MARK = "Not run by the tests:"

_FENCE = re.compile(r"^```(\w*)[^\n]*\n(.*?)^```[ \t]*$", re.S | re.M)


def _name(page: Path) -> str:
    return str(page.relative_to(ROOT))


def _blocks(language: str):
    """(page, line, code, paragraph before it) of every fenced block of that language."""
    found = []
    for page in PAGES:
        text = page.read_text(encoding="utf-8")
        for match in _FENCE.finditer(text):
            if match.group(1) != language:
                continue
            line = text.count("\n", 0, match.start()) + 1
            before = text[:match.start()].rstrip().split("\n\n")[-1].strip()
            found.append((page, line, match.group(2), before))
    return found


def _example_robot_data_or_skip() -> None:
    try:
        from comanip_ros.core.robots import example_robot_data_dir

        example_robot_data_dir()
    except Exception as exc:  # ModelError; or pinocchio missing
        pytest.skip(f"example-robot-data is needed: {exc}")


# ------------------------------------------------------------------------------------ the quick-start file
_LINE_PATTERNS = [
    r"double support: radii (\S+) (\S+) (\S+) m/s\^2, horizontal area (\S+) \(m/s\^2\)\^2",
    r"torque-limit set: horizontal area (\S+) \(m/s\^2\)\^2, guaranteed acceleration (\S+) m/s\^2, s_out (\S+)",
    r"single support: horizontal area (\S+) \(m/s\^2\)\^2",
    r"friction set: empty (False|True), horizontal area (\S+) \(m/s\^2\)\^2, guaranteed acceleration (\S+) m/s\^2",
]


def _numbers(text: str) -> list:
    """The values of the four promised lines in ``text``, in order. :raises AssertionError: one missing."""
    values = []
    for pattern in _LINE_PATTERNS:
        match = re.search(pattern, text)
        assert match, f"no line matching {pattern!r} in:\n{text}"
        values += [g if g in ("False", "True") else float(g) for g in match.groups()]
    return values


def test_the_api_quickstart_runs_and_prints_what_the_docs_show():
    _example_robot_data_or_skip()
    run = subprocess.run([sys.executable, str(QUICKSTART)], cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stderr
    printed = _numbers(run.stdout)
    shown = _numbers((ROOT / "docs" / "python-api.md").read_text(encoding="utf-8"))
    assert [p for p in printed if isinstance(p, str)] == [s for s in shown if isinstance(s, str)] == ["False"]
    assert [p for p in printed if not isinstance(p, str)] == pytest.approx(
        [s for s in shown if not isinstance(s, str)], rel=1e-2)
    radii, area, torque_horizontal_area, guaranteed, s_out, single = printed[:3], printed[3], printed[4], printed[5], \
        printed[6], printed[7]
    friction_horizontal_area, friction_guaranteed_acceleration = printed[9], printed[10]
    assert radii == sorted(radii, reverse=True) and radii[2] > 0
    assert 0 < s_out <= 1 + 1e-9  # the ellipsoid (17) contains the torque-limit set
    assert single < area  # single support shrinks the balance measure
    assert 0 < friction_horizontal_area <= torque_horizontal_area < area  # F inside Z, Z's shadow inside the ellipse's
    assert 0 < friction_guaranteed_acceleration <= guaranteed + 1e-2


# ------------------------------------------------------------------------------------------- python blocks
PYTHON_BLOCKS = _blocks("python")


def test_the_docs_have_python_blocks():
    assert len(PYTHON_BLOCKS) >= 4, [f"{_name(p)}:{n}" for p, n, _, _ in PYTHON_BLOCKS]


@pytest.mark.parametrize("page, line, code, before", PYTHON_BLOCKS,
                         ids=[f"{_name(p)}:{n}" for p, n, _, _ in PYTHON_BLOCKS])
def test_every_python_block_runs(page, line, code, before, monkeypatch):
    if before.startswith(SKIP_MARK):
        reason = before[len(SKIP_MARK):].strip()
        assert reason, f"{_name(page)}:{line}: a block left out must say why"
        pytest.skip(reason)
    if "PRESETS" in code or "examples/" in code:
        _example_robot_data_or_skip()
    monkeypatch.chdir(ROOT)
    namespace = {"__name__": "__main__"}
    exec(compile(code, f"{_name(page)}:{line}", "exec"), namespace)  # noqa: S102 - the docs' own code


# ---------------------------------------------------------------------------------- comanip command lines
def _command_lines():
    """(page, line, arguments after 'comanip') of every comanip command of the ```bash blocks."""
    commands = []
    for page, first, code, _ in _blocks("bash"):
        lines = code.split("\n")
        k = 0
        while k < len(lines):
            start, text = k, lines[k]
            while text.rstrip().endswith("\\") and k + 1 < len(lines):  # continuation lines
                k += 1
                text = text.rstrip()[:-1] + " " + lines[k]
            k += 1
            try:
                tokens = shlex.split(text, comments=True)
            except ValueError as exc:
                raise AssertionError(f"{_name(page)}:{first + 1 + start}: {text!r}: {exc}") from None
            segment = []
            for token in tokens + ["&&"]:
                if token in ("&&", "||", ";", "|"):
                    if segment[:1] == ["comanip"]:
                        commands.append((page, first + 1 + start, segment[1:]))
                    elif segment[:4] == ["ros2", "run", "comanip_ros", "comanip"]:
                        commands.append((page, first + 1 + start, segment[4:]))
                    segment = []
                else:
                    segment.append(token)
    return commands


COMMANDS = _command_lines()


def test_the_docs_have_comanip_commands():
    used = {args[0] for _, _, args in COMMANDS if args}
    assert {"demo", "analyze", "figures", "study", "robots"} <= used, used


@pytest.mark.parametrize("page, line, args", COMMANDS, ids=[f"{_name(p)}:{n}" for p, n, _ in COMMANDS])
def test_every_comanip_command_parses(page, line, args):
    from comanip_ros.cli.main import build_parser

    where = f"{_name(page)}:{line}: comanip {shlex.join(args)}"
    try:
        parsed = build_parser().parse_args(args)
    except SystemExit as exc:
        assert exc.code == 0, f"{where}: refused by the parser (exit code {exc.code})"
        return
    named = list(getattr(parsed, "config", None) or []) + [getattr(parsed, "spec", None) or ""]
    for value in named:
        path = value.split("=", 1)[-1]
        if path.startswith(("config/", "examples/")):
            assert (ROOT / path).is_file(), f"{where}: {path} is not a file of the repository"


# ---------------------------------------------------------------------------------------------- links
_LINK = re.compile(r"!?\[[^\]\n]*\]\(([^)\s]+)\)")


def _slug(heading: str) -> str:
    """GitHub's anchor of a heading: lower case, punctuation dropped, spaces to hyphens."""
    text = re.sub(r"[`*]", "", heading.strip().lower())
    return re.sub(r"[^\w\- ]", "", text).replace(" ", "-")


def _anchors(page: Path) -> set:
    text = _FENCE.sub("", page.read_text(encoding="utf-8"))
    return {_slug(m.group(1)) for m in re.finditer(r"^#+\s+(.*)$", text, re.M)}


def _links():
    links = []
    for page in PAGES:
        text = _FENCE.sub("", page.read_text(encoding="utf-8"))
        for match in _LINK.finditer(text):
            target = match.group(1)
            if re.match(r"^[a-z][a-z0-9+.-]*:", target):  # https:, mailto: ...
                continue
            links.append((page, target))
    return links


LINKS = _links()


def test_the_docs_link_each_other():
    assert len(LINKS) >= 20
    linked = {(page.parent / t.split("#")[0]).resolve() for page, t in LINKS if t.split("#")[0]}
    for page in PAGES[1:]:
        assert page.resolve() in linked, f"{_name(page)} is linked from no page"


@pytest.mark.parametrize("page, target", LINKS, ids=[f"{_name(p)}->{t}" for p, t in LINKS])
def test_every_relative_link_points_at_a_file(page, target):
    path, _, anchor = target.partition("#")
    file = (page.parent / path).resolve() if path else page.resolve()
    assert file.is_relative_to(ROOT), f"{_name(page)}: {target} leads out of the repository"
    assert file.exists(), f"{_name(page)}: {target}: no such file"
    if anchor and file.suffix == ".md":
        assert anchor in _anchors(file), f"{_name(page)}: {target}: no heading with that anchor"
