"""The package's ROS interfaces (comanip_ros/interfaces/: msg/BalanceMetrics.msg, srv/EvaluatePosture.srv)
against the record of results (comanip_ros.core.metrics) and the build, read as text: no ROS needed.

Every metric the record marks ``message=True`` is a field of the message, of its name, with a type that
fits its shape, kind and unit, its unit first in the field's comment; every field is a metric or one of
the few the record does not hold (:data:`NOT_IN_RECORD`). The service's request and response are the
issue's. CMakeLists.txt generates every interface file and depends on every package their fields use,
as package.xml does; docs/node.md documents every field. (test_colcon_build.py checks the built ones.)
"""

from __future__ import annotations

import configparser
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Optional

import pytest

from comanip_ros.core.feasible_set import FeasibleSet
from comanip_ros.core.metrics import RECORD, message_fields, metric
from comanip_ros.pipeline.diagnostics import balance_level

ROOT = Path(__file__).resolve().parents[1]
INTERFACES = ROOT / "comanip_ros" / "interfaces"  # (shipped in the package: rosbags reads them without ROS)
MSG = INTERFACES / "msg" / "BalanceMetrics.msg"
SRV = INTERFACES / "srv" / "EvaluatePosture.srv"

#: The message's fields the record has no metric for: (type, why).
NOT_IN_RECORD = {
    "header": ("std_msgs/Header", "stamp: the joint state's (the record's `stamp`); frame_id: the outputs' frame"),
    "level": ("uint8", "the balance level: OK, WARN or ERROR"),
    "feasible_set": ("uint8", "which feasible set's numbers are filled: NONE, TORQUE or FRICTION"),
    "friction_stamp": ("builtin_interfaces/Time", "the stamp of the cycle the friction set was computed for"),
}
#: Record metrics carried by a part of another field.
INSIDE = {"stamp": "header"}
#: The balance level's constants: diagnostic_msgs/DiagnosticStatus's values of the same names.
DIAGNOSTIC_LEVELS = {"OK": 0, "WARN": 1, "ERROR": 2}
INTEGERS = ("uint8", "uint16", "uint32", "uint64", "int8", "int16", "int32", "int64")


@dataclass(frozen=True)
class Field:
    type: str  # as written: float64, geometry_msgs/Vector3 ...
    name: str
    array: Optional[str]  # None: a single value; "": unbounded; "3": fixed; "<=3": bounded
    comment: str

    @property
    def spelled(self) -> str:
        return self.type + ("" if self.array is None else f"[{self.array}]")


@dataclass
class Interface:
    fields: dict  # name -> Field, in order
    constants: dict  # name -> (type, value)


_LINE = re.compile(r"^(?P<type>[A-Za-z][\w/]*)(?:\[(?P<array><=\d+|\d*)\])?\s+(?P<name>\w+)"
                   r"(?:\s*=\s*(?P<value>[^#]+?)|\s+(?P<default>[^#\s][^#]*?))?\s*(?:#\s?(?P<comment>.*))?$")


def parse(text: str) -> Interface:
    """A .msg text (or one part of a .srv): its fields and constants."""
    fields, constants = {}, {}
    for number, raw in enumerate(text.splitlines(), 1):
        line = raw.strip()
        if not line or line.startswith("#"):
            continue
        m = _LINE.match(line)
        assert m, f"line {number} is neither a field nor a constant: {raw!r}"
        name = m["name"]
        assert name not in fields and name not in constants, f"{name} twice"
        if m["value"] is not None:
            constants[name] = (m["type"], int(m["value"]) if m["type"] in INTEGERS else m["value"].strip())
        else:
            fields[name] = Field(m["type"], name, m["array"], (m["comment"] or "").strip())
    return Interface(fields, constants)


def service(text: str) -> tuple[Interface, Interface]:
    request, response = re.split(r"^---\s*$", text, flags=re.M)
    return parse(request), parse(response)


def message() -> Interface:
    return parse(MSG.read_text())


def _fits(m, f: Field) -> bool:
    """Whether field ``f``'s type carries metric ``m``'s values (shape, kind, unit)."""
    shape, kind = tuple(m.shape), m.kind
    if kind == "text":  # contacts: the frames, each a string (the CSV joins them by '|')
        return f.type == "string" and (f.array is None or (f.array == "" and m.name == "contacts"))
    if kind == "flag":
        return f.spelled == "bool"
    if kind == "count":
        return f.type in INTEGERS and f.type.startswith("uint") and f.array is None
    if kind == "time":
        return f.spelled == "builtin_interfaces/Time"
    if shape == ():
        return f.spelled == "float64"
    if shape == (3,):  # a position is a point; an acceleration a vector, or three numbers (the radii)
        return f.spelled == ("geometry_msgs/Point" if m.unit == "m" else "geometry_msgs/Vector3") or \
            (f.spelled == "float64[3]" and m.unit != "m")
    if shape == (3, 3):  # the axes: the rotation whose columns they are
        return f.spelled == "geometry_msgs/Quaternion"
    if shape == (-1, 2):  # a polygon's vertices: a sequence of vectors (z = 0)
        return f.spelled in ("geometry_msgs/Vector3[]", "geometry_msgs/Point[]")
    return False


def test_every_message_metric_is_a_field_of_its_name_and_a_fitting_type():
    fields = message().fields
    assert message_fields(), "the record marks no metric for the message"
    for name in message_fields():
        m = metric(name)
        if name in INSIDE:
            assert INSIDE[name] in fields, f"{name}: carried by {INSIDE[name]}, which the message lacks"
            continue
        assert name in fields, f"the record's message metric {name} is not a field of BalanceMetrics.msg"
        assert _fits(m, fields[name]), \
            f"{name}: {fields[name].spelled} does not carry a {m.kind} of shape {m.shape} ({m.unit or 'no unit'})"


def test_every_field_is_a_message_metric_or_named_here():
    fields = message().fields
    carried = set(message_fields()) - set(INSIDE)
    for name, f in fields.items():
        if name in NOT_IN_RECORD:
            assert f.spelled == NOT_IN_RECORD[name][0], f"{name}: {f.spelled}, not {NOT_IN_RECORD[name][0]}"
            continue
        assert name in carried, (f"BalanceMetrics.{name} is no metric of the record with message=True "
                                 "(comanip_ros/core/metrics.py) nor one of NOT_IN_RECORD")
    not_message = {m.name for m in RECORD if not m.message}
    assert not not_message & set(fields), "a field whose metric the record keeps out of the message"


def test_each_field_comment_starts_with_the_metric_unit():
    """The .msg is what `ros2 interface show` prints: each number's unit is there, the record's."""
    fields = message().fields
    for name in set(message_fields()) & set(fields):
        unit = metric(name).unit
        if unit:
            assert fields[name].comment.startswith(unit + ":"), \
                f"{name}: its comment {fields[name].comment!r} does not start with its unit '{unit}:'"
        else:
            assert fields[name].comment, f"{name}: no comment"


def test_level_constants_are_the_balance_levels_with_diagnostic_values():
    constants = message().constants
    levels = {balance_level(value, 2.0, 1.0) for value in (3.0, 1.5, 0.5)}  # above, between, below
    assert levels == set(DIAGNOSTIC_LEVELS)
    for name, value in DIAGNOSTIC_LEVELS.items():
        assert constants.get(name) == ("uint8", value), f"BalanceMetrics.{name}: {constants.get(name)}"


def test_feasible_set_constants_are_the_feasible_sets_in_order_in_the_message_and_the_request():
    expected = {member.name: ("uint8", i) for i, member in enumerate(FeasibleSet)}
    assert list(expected) == ["NONE", "TORQUE", "FRICTION"]
    msg = message().constants
    request, _ = service(SRV.read_text())
    for name, value in expected.items():
        assert msg.get(name) == value, f"BalanceMetrics.{name}: {msg.get(name)}, not {value}"
        assert request.constants.get(name) == value, f"EvaluatePosture request {name}: {request.constants.get(name)}"
    assert set(request.constants) == set(expected), "the request's constants are the feasible sets' only"


def test_the_service_asks_for_a_posture_and_answers_with_the_message():
    request, response = service(SRV.read_text())
    assert {n: f.spelled for n, f in request.fields.items()} == {
        "joint_state": "sensor_msgs/JointState",
        "has_base_orientation": "bool", "base_orientation": "geometry_msgs/Quaternion",
        "has_base_twist": "bool", "base_twist": "geometry_msgs/Twist",
        "contacts": "string[]", "feasible_set": "uint8",
    }
    assert {n: f.spelled for n, f in response.fields.items()} == {
        "success": "bool", "reason": "string", "metrics": "BalanceMetrics"}
    assert not response.constants
    for f in [*request.fields.values(), *response.fields.values()]:
        assert f.comment, f"EvaluatePosture.{f.name}: no comment (ros2 interface show prints them)"


def _cmake_interfaces() -> tuple[list, list]:
    """CMakeLists.txt's rosidl_generate_interfaces: (its files, its DEPENDENCIES)."""
    text = (ROOT / "CMakeLists.txt").read_text()
    block = re.search(r"rosidl_generate_interfaces\(\$\{PROJECT_NAME\}(.*?)\)", text, re.S)
    assert block, "CMakeLists.txt has no rosidl_generate_interfaces(${PROJECT_NAME} ...)"
    words = re.findall(r'"([^"]+)"|(\S+)', block[1])
    words = [a or b for a, b in words]
    cut = words.index("DEPENDENCIES")
    return words[:cut], words[cut + 1:]


def _used_packages() -> set:
    used = set()
    for path in (MSG, SRV):
        for part in service(path.read_text()) if path.suffix == ".srv" else (parse(path.read_text()),):
            used |= {f.type.split("/")[0] for f in part.fields.values() if "/" in f.type}
    return used


def test_cmake_generates_every_interface_and_depends_on_what_they_use():
    files, dependencies = _cmake_interfaces()
    on_disk = sorted(str(p.relative_to(ROOT)) for folder in ("msg", "srv", "action")
                     for p in (INTERFACES / folder).glob("*") if p.is_file())
    assert sorted(files) == on_disk
    assert _used_packages() <= set(dependencies), f"DEPENDENCIES lack {_used_packages() - set(dependencies)}"
    for package in dependencies:
        assert re.search(rf"find_package\({package} REQUIRED\)", (ROOT / "CMakeLists.txt").read_text()), package


def test_package_xml_declares_the_interface_build():
    xml = (ROOT / "package.xml").read_text()
    assert "<build_type>ament_cmake</build_type>" in xml
    for tool in ("ament_cmake", "ament_cmake_python", "rosidl_default_generators"):
        assert f"<buildtool_depend>{tool}</buildtool_depend>" in xml, tool
    assert "<exec_depend>rosidl_default_runtime</exec_depend>" in xml
    assert "<member_of_group>rosidl_interface_packages</member_of_group>" in xml
    _, dependencies = _cmake_interfaces()
    for package in dependencies:
        assert f"<depend>{package}</depend>" in xml or \
            (f"<build_depend>{package}</build_depend>" in xml and f"<exec_depend>{package}</exec_depend>" in xml), \
            f"package.xml does not depend on {package} (build and run)"


def console_scripts() -> dict:
    """setup.cfg's console scripts, read as CMakeLists.txt reads them: ``{name: (module, function)}``."""
    config = configparser.ConfigParser()
    config.read(ROOT / "setup.cfg")
    found = {}
    for line in config["options.entry_points"]["console_scripts"].splitlines():
        if line.strip():
            m = re.fullmatch(r"([A-Za-z0-9_]+)=([A-Za-z0-9_.]+):([A-Za-z0-9_]+)", line.replace(" ", ""))
            assert m, f"setup.cfg: {line!r} is not `name = module:function` (CMakeLists.txt reads that form)"
            found[m[1]] = (m[2], m[3])
    return found


def test_console_scripts_are_setup_cfg_s_for_pip_and_colcon_alike():
    import ast

    scripts = console_scripts()
    assert set(scripts) == {"comanip", "comanip_node", "comanip_demo_publisher"}
    for name, (module, function) in scripts.items():
        path = ROOT.joinpath(*module.split("."))
        path = path / "__init__.py" if path.is_dir() else path.with_suffix(".py")
        tree = ast.parse(path.read_text())
        defined = {n.name for n in tree.body if isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef))} | \
            {a.asname or a.name for n in tree.body if isinstance(n, ast.ImportFrom) for a in n.names}
        assert function in defined, f"{name}: {module} defines no {function}"
    # pip's: setuptools reads the same section (setup.py gives none of its own)
    setupcfg = pytest.importorskip("setuptools.config.setupcfg")
    read = setupcfg.read_configuration(str(ROOT / "setup.cfg"))["options"]["entry_points"]["console_scripts"]
    assert sorted(line.replace(" ", "") for line in read) == \
        sorted(f"{n}={m}:{f}" for n, (m, f) in scripts.items())
    assert "entry_points" not in (ROOT / "setup.py").read_text().split("setup(", 1)[1].replace(
        "# entry_points", ""), "setup.py gives entry_points too: they would replace setup.cfg's for pip"


def _documented(heading: str, table: str) -> dict:
    """``{field: its row}`` of the table whose header starts with ``| <table> |`` under docs/node.md's
    "## Interfaces" section's subsection ``### <heading>``."""
    text = (ROOT / "docs" / "node.md").read_text()
    section = re.search(r"^## Interfaces\n(.*?)(?=^## |\Z)", text, re.S | re.M)
    assert section, "docs/node.md has no '## Interfaces' section"
    sub = re.search(rf"^### {re.escape(heading)}\n(.*?)(?=^### |\Z)", section[1], re.S | re.M)
    assert sub, f"docs/node.md's Interfaces section has no '### {heading}'"
    rows = re.search(rf"^\| {table} \|.*?\n((?:\|.*\n)+)", sub[1], re.M)
    assert rows, f"docs/node.md, {heading}: no table '| {table} |'"
    return {m[1]: m[0] for m in re.finditer(r"^\| `(\w+)` \|.*$", rows[1], re.M)}


def test_docs_document_every_field_of_both_interfaces_with_its_type_and_unit():
    request, response = service(SRV.read_text())
    for heading, table, part in (("comanip_ros/msg/BalanceMetrics", "field", message()),
                                 ("comanip_ros/srv/EvaluatePosture", "request field", request),
                                 ("comanip_ros/srv/EvaluatePosture", "response field", response)):
        rows = _documented(heading, table)
        assert list(rows) == list(part.fields), f"docs/node.md, {heading} ({table}): the fields, in order"
        for name, f in part.fields.items():
            spelled = f.spelled if "/" in f.type or f.type in INTEGERS or f.type in ("float64", "bool", "string") \
                else f"comanip_ros/{f.spelled}"
            cells = [c.strip() for c in rows[name].strip("|").split("|")]
            assert cells[1] == f"`{spelled}`", f"docs/node.md: {name}'s type {cells[1]}, not `{spelled}`"
            unit = metric(name).unit if name in message_fields() and part is not request else ""
            if unit:
                assert cells[2] == unit, f"docs/node.md: {name}'s unit {cells[2]!r}, not the record's {unit!r}"
