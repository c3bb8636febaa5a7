"""Each parameter default written once (issue 27): the schema (``pipeline/config.py`` ``PARAMS``,
``CONTACT_PARAMS``; the friction values' defaults are ``ContactFriction``'s fields) is the one place,
and every other place that states a default is compared with it here: the dataclasses' fields, the
parameter files (``config/*.yaml``), the launch files' arguments (``launch/*.launch.py``: their source
without ROS, the launch description as ``launch`` loads it with ROS), and ``FRICTION_FIELDS``, the
one table of the friction values' three names. (docs/node.md's parameter table:
test_pipeline.py ``test_the_node_doc_parameter_table_is_the_schema``.)
"""

from __future__ import annotations

import ast
import re
import dataclasses
from pathlib import Path

import pytest
import yaml

from comanip_ros.feasible.wrench_cone import ContactFriction
from comanip_ros.pipeline.config import (CONTACT_PARAMS, FRICTION_FIELDS, PARAMS, ContactConfig, ParameterError,
                                         PipelineConfig, launch_argument_default, load_parameter_file)

ROOT = Path(__file__).resolve().parent.parent
CONFIG = ROOT / "comanip_ros" / "pipeline" / "config.py"
#: The node's parameter files (diagnostic_aggregator.yaml configures the aggregator, not the node).
PARAMETER_FILES = sorted(p for p in (ROOT / "config").glob("*.yaml") if p.name != "diagnostic_aggregator.yaml")
LAUNCH_FILES = sorted((ROOT / "launch").glob("*.launch.py"))
#: Parameters every ROS 2 node has (rclpy's, not the schema's), with their default as launch text.
ROS_OWN = {"use_sim_time": "false"}
#: What the commented contact example of config/default.yaml sets other than the default: a sole with a
#: force/torque sensor (the defaults, a point contact always on, would need no example).
EXAMPLE_CHOICES = {"kind": "surface", "source": "wrench", "topic": "/left_ankle_ft"}


# ---------------------------------------------------------------------------- the dataclasses
def _default_yaml_contact_example() -> dict:
    """The contact parameters of config/default.yaml's commented example (``# contact:`` ...)."""
    lines = (ROOT / "config" / "default.yaml").read_text().splitlines()
    start = next(i for i, line in enumerate(lines) if line.strip() == "# contact:")
    block = []
    for line in lines[start:]:
        if not line.startswith("    # ") or line.startswith("    # ---"):
            break
        block.append(line[len("    # "):])
    (example,) = yaml.safe_load("\n".join(block))["contact"].values()
    return example


def test_the_dataclasses_defaults_are_default_yamls_values():
    """config/default.yaml writes every default out (for the user to read): PipelineConfig() is what it
    gives, and ContactConfig(frame) what its commented contact example gives, but the example's choices."""
    assert PipelineConfig() == PipelineConfig.from_parameters(load_parameter_file(ROOT / "config" / "default.yaml"))
    example = _default_yaml_contact_example()
    assert {k: example[k] for k in EXAMPLE_CHOICES} == EXAMPLE_CHOICES
    flat = {"contacts": ["foot"], **{f"contact.foot.{k}": v for k, v in example.items() if k not in EXAMPLE_CHOICES}}
    (contact,) = PipelineConfig.from_parameters(flat).contacts
    assert contact == ContactConfig("foot")
    assert set(example) == {p.name for p in CONTACT_PARAMS}


def test_the_dataclasses_fields_are_the_schemas_parameters():
    """A field per parameter, of its name (the effort limits: one field for two parameters)."""
    fields = {f.name for f in dataclasses.fields(PipelineConfig)}
    assert fields == {p.name for p in PARAMS} - {"effort_limit_joints", "effort_limit_values"} | {"effort_limits"}
    assert [f.name for f in dataclasses.fields(ContactConfig)] == ["frame"] + [p.name for p in CONTACT_PARAMS]


def _class_fields(tree: ast.Module, name: str) -> dict[str, ast.expr]:
    (cls,) = [n for n in tree.body if isinstance(n, ast.ClassDef) and n.name == name]
    return {s.target.id: s.value for s in cls.body if isinstance(s, ast.AnnAssign) and s.value is not None}


def _is_call(expr: ast.expr, function: str, argument: str) -> bool:
    return (isinstance(expr, ast.Call) and isinstance(expr.func, ast.Name) and expr.func.id == function
            and [a.value for a in expr.args if isinstance(a, ast.Constant)] == [argument])


def default_literals(source: str) -> list[str]:
    """Where pipeline/config.py's source writes a default again: a PipelineConfig or ContactConfig field
    that does not read its parameter's schema default, a friction parameter whose schema default is not
    ContactFriction's (``_friction_default``)."""
    tree = ast.parse(source)
    problems = []
    for field, value in _class_fields(tree, "PipelineConfig").items():
        if field == "effort_limits":  # two parameters' defaults, read in a factory
            ok = "effort_limit_joints" in ast.unparse(value) and "effort_limit_values" in ast.unparse(value)
        elif field == "contacts":
            ok = "_PARAM_BY_NAME['contacts'].default" in ast.unparse(value)
        else:
            ok = _is_call(value, "_default", field)
        if not ok:
            problems.append(f"PipelineConfig.{field} = {ast.unparse(value)}")
    problems += [f"ContactConfig.{field} = {ast.unparse(value)}"
                 for field, value in _class_fields(tree, "ContactConfig").items()
                 if not _is_call(value, "_contact_default", field)]
    friction = {row.parameter for row in FRICTION_FIELDS}
    for node in ast.walk(tree):
        if (isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id == "Param"
                and isinstance(node.args[0], ast.Constant) and node.args[0].value in friction
                and not _is_call(node.args[1], "_friction_default", node.args[0].value)):
            problems.append(f"Param({node.args[0].value!r}, {ast.unparse(node.args[1])}, ...)")
    return problems


def test_no_default_is_written_again_in_the_config_module():
    assert default_literals(CONFIG.read_text()) == []


def test_a_default_written_again_is_found():
    """The check above finds what it is for: a literal back in a field, in a friction parameter."""
    source = CONFIG.read_text()
    field = '    marker_rate: float = _default("marker_rate")\n'
    contact = '    mu: float = _contact_default("mu")\n'
    param = 'Param("pyramid_faces", _friction_default("pyramid_faces"),'
    assert field in source and contact in source and param in source
    mutated = (source.replace(field, "    marker_rate: float = 30.0\n").replace(contact, "    mu: float = 0.7\n")
               .replace(param, 'Param("pyramid_faces", 4,'))
    assert default_literals(mutated) == ["PipelineConfig.marker_rate = 30.0", "ContactConfig.mu = 0.7",
                                         "Param('pyramid_faces', 4, ...)"]


# ---------------------------------------------------------------------------- the friction names
#: A value other than the default for each friction parameter, and the ContactFriction fields it sets.
FRICTION_SAMPLES = {
    "mu": (0.45, {"mu": 0.45}),
    "f_min": (12.5, {"f_min": 12.5}),
    "friction_normal": ("-y", {"normal_frame": "contact", "normal_axis": "-y"}),
    "pyramid_faces": (7, {"faces": 7}),
    "sole_half_length": (0.13, {"half_length": 0.13}),
    "sole_half_width": (0.04, {"half_width": 0.04}),
    "sole_offset": ([0.02, -0.01, -0.03], {"sole_offset": (0.02, -0.01, -0.03)}),
}


def test_the_friction_table_covers_every_friction_value_once():
    fields = [f for row in FRICTION_FIELDS for f in row.fields]
    assert sorted(fields) == sorted(f.name for f in dataclasses.fields(ContactFriction))
    assert {row.parameter for row in FRICTION_FIELDS} == set(FRICTION_SAMPLES)
    assert {row.parameter for row in FRICTION_FIELDS} <= {p.name for p in CONTACT_PARAMS}


@pytest.mark.parametrize("row", FRICTION_FIELDS, ids=lambda row: row.parameter)
def test_each_friction_row_against_the_parameter_the_field_and_the_study_key(row):
    """Each row's parameter sets its ContactFriction fields in the node, its study keys the same fields
    in a study, and the parameter's default is the fields' defaults."""
    from comanip_ros.study.spec import parse_spec

    value, fields = FRICTION_SAMPLES[row.parameter]
    assert tuple(fields) == row.fields
    (contact,) = PipelineConfig.from_parameters({"contacts": ["foot"], f"contact.foot.{row.parameter}": value}).contacts
    got = contact.friction()
    assert {f: getattr(got, f) for f in row.fields} == fields
    assert got == ContactFriction(**fields)  # and nothing else changed
    study = parse_spec({"robot": "talos", "postures": {"p": {}},
                        "friction": {k: list(v) if isinstance(v, tuple) else v  # (as YAML gives it)
                                     for k, v in zip(row.study_keys, fields.values())}})
    assert study.friction.default == ContactFriction(**fields)
    default = next(p.default for p in CONTACT_PARAMS if p.name == row.parameter)
    assert row.to_parameter(*(getattr(ContactFriction(), f) for f in row.fields)) == default
    assert ContactConfig("foot").friction() == ContactFriction()


def test_the_study_takes_the_tables_keys_and_no_other():
    from comanip_ros.study.spec import StudySpecError, parse_spec

    with pytest.raises(StudySpecError, match="friction") as caught:
        parse_spec({"robot": "talos", "postures": {"p": {}}, "friction": {"pyramid_faces": 4}})
    for key in (k for row in FRICTION_FIELDS for k in row.study_keys):
        assert key in str(caught.value)


def test_friction_normal_maps_both_ways():
    (row,) = [r for r in FRICTION_FIELDS if r.parameter == "friction_normal"]
    for value in ("world", "x", "y", "z", "-x", "-y", "-z"):
        assert row.to_parameter(*row.to_fields(value)) == value
    assert row.to_fields("world") == ("world", "z")  # a level floor: world z up
    with pytest.raises(ValueError, match="world axis"):
        row.to_parameter("world", "x")


# ---------------------------------------------------------------------------- the parameter files
@pytest.mark.parametrize("path", PARAMETER_FILES, ids=lambda p: p.name)
def test_every_parameter_file_key_is_the_schemas_and_every_value_valid(path):
    flat = load_parameter_file(path)
    frames = [f for f in flat.get("contacts", []) if f]
    known = {p.name for p in PARAMS} | {f"contact.{f}.{p.name}" for f in frames for p in CONTACT_PARAMS}
    assert set(flat) <= known, set(flat) - known
    config = PipelineConfig.from_parameters(flat)  # every value valid (ParameterError names the first bad one)
    assert [c.frame for c in config.contacts] == frames


def test_default_yaml_gives_each_parameter_its_schema_default():
    flat = load_parameter_file(ROOT / "config" / "default.yaml")
    assert set(flat) == {p.name for p in PARAMS}
    for p in PARAMS:
        # [""] and [0.0] are the typed spellings of an empty list (see the file's head)
        assert flat[p.name] == p.default or {repr(flat[p.name]), repr(p.default)} <= {"['']", "[0.0]"}, p.name


def test_a_parameter_file_with_a_key_outside_the_schema_is_refused(tmp_path):
    """(What the test above relies on for 'every value valid'.)"""
    path = tmp_path / "bad.yaml"
    path.write_text("/**:\n  ros__parameters:\n    contacts: [foot]\n    contact:\n      foot: {pyramid_face: 4}\n")
    with pytest.raises(ParameterError, match="contact.foot.pyramid_face"):
        PipelineConfig.from_parameters(load_parameter_file(path))


# ---------------------------------------------------------------------------- the launch files
def _call_name(node: ast.AST) -> str:
    if isinstance(node, ast.Call):
        return node.func.id if isinstance(node.func, ast.Name) else getattr(node.func, "attr", "")
    return ""


def _keyword(call: ast.Call, name: str):
    return next((k.value for k in call.keywords if k.arg == name), None)


def _read_arguments(expr: ast.expr, assigned: dict[str, ast.expr]) -> set[str]:
    """The launch arguments (``LaunchConfiguration("name")``) an expression reads, through the names
    assigned in its function."""
    found = set()
    for node in ast.walk(expr):
        if _call_name(node) == "LaunchConfiguration" and isinstance(node.args[0], ast.Constant):
            found.add(node.args[0].value)
        elif isinstance(node, ast.Name) and node.id in assigned:
            found |= _read_arguments(assigned[node.id], {k: v for k, v in assigned.items() if k != node.id})
    return found


def launch_file_problems(source: str) -> list[str]:
    """What in a launch file's source disagrees with the schema: a parameter it gives comanip_node
    that the schema does not know, a launch argument setting a parameter under another name, or whose
    default is written again and differs (or is not read from ``launch_argument_default``), a launch
    argument named as a parameter that does not set it."""
    tree = ast.parse(source)
    arguments = {}
    for node in ast.walk(tree):
        if _call_name(node) == "DeclareLaunchArgument":
            arguments[node.args[0].value] = _keyword(node, "default_value")
    schema = {p.name for p in PARAMS}
    problems, set_by_arguments = [], set()
    for function in (n for n in ast.walk(tree) if isinstance(n, ast.FunctionDef)):
        assigned = {t.id: n.value for n in ast.walk(function) if isinstance(n, ast.Assign)
                    for t in n.targets if isinstance(t, ast.Name)}
        for node in ast.walk(function):
            executable = _keyword(node, "executable") if _call_name(node) == "Node" else None
            if not (isinstance(executable, ast.Constant) and executable.value == "comanip_node"):
                continue
            for item in getattr(_keyword(node, "parameters"), "elts", []):
                for key, value in zip(getattr(item, "keys", []), getattr(item, "values", [])):
                    name = key.value
                    if name not in schema and name not in ROS_OWN:
                        problems.append(f"comanip_node parameter '{name}' is not in the schema")
                        continue
                    for argument in _read_arguments(value, assigned):
                        set_by_arguments.add(argument)
                        if argument != name:
                            problems.append(f"launch argument '{argument}' sets the parameter '{name}'")
                            continue
                        default = arguments.get(argument)
                        expected = ROS_OWN.get(name) or launch_argument_default(name)
                        if isinstance(default, ast.Constant):
                            if default.value != expected:
                                problems.append(f"{argument}:= defaults to {default.value!r}, the schema to "
                                                f"{expected!r}")
                        elif not _is_call(default, "launch_argument_default", name):
                            problems.append(f"{argument}:= defaults to {ast.unparse(default)}, not the schema's")
    problems += [f"launch argument '{a}' is named as a parameter but does not set it"
                 for a in sorted(set(arguments) & schema - set_by_arguments)]
    return problems


@pytest.mark.parametrize("path", LAUNCH_FILES, ids=lambda p: p.name)
def test_the_launch_files_arguments_are_the_schemas(path):
    assert launch_file_problems(path.read_text()) == []


def test_the_launch_check_finds_a_default_written_again_and_a_parameter_outside_the_schema():
    source = (ROOT / "launch" / "demo.launch.py").read_text()
    default = 'default_value=launch_argument_default("feasible_set")'
    given = '{"feasible_set": feasible_set}'
    assert default in source and given in source
    assert launch_file_problems(source.replace(default, 'default_value="none"')) == []  # the same text: agrees
    assert launch_file_problems(source.replace(default, 'default_value="torque"')) == [
        "feasible_set:= defaults to 'torque', the schema to 'none'"]
    assert launch_file_problems(source.replace(default, 'default_value=LaunchConfiguration("rviz")')) == [
        "feasible_set:= defaults to LaunchConfiguration('rviz'), not the schema's"]
    assert launch_file_problems(source.replace(given, '{"feasible_sets": feasible_set}')) == [
        "comanip_node parameter 'feasible_sets' is not in the schema",
        "launch argument 'feasible_set' is named as a parameter but does not set it"]
    comanip = (ROOT / "launch" / "comanip.launch.py").read_text()
    sim_time = 'DeclareLaunchArgument("use_sim_time", default_value="false"'
    assert sim_time in comanip
    assert launch_file_problems(comanip.replace(sim_time, sim_time.replace("false", "true"))) == [
        "use_sim_time:= defaults to 'true', the schema to 'false'"]


@pytest.mark.parametrize("path", LAUNCH_FILES, ids=lambda p: p.name)
def test_the_loaded_launch_descriptions_defaults_are_the_schemas(path):
    """With ROS: the launch description as ``ros2 launch`` loads it; each argument its source declares
    is there, and the default of each that is a parameter's is the schema's text."""
    import rosnode  # skips (or, with COMANIP_REQUIRE_ROS=1, fails) where ROS 2 is not installed

    rosnode.require_package()  # (comanip.launch.py lists the package's parameter files)
    from launch import LaunchContext
    from launch.launch_description_sources import get_launch_description_from_python_launch_file
    from launch.utilities import perform_substitutions

    description = get_launch_description_from_python_launch_file(str(path))
    context = LaunchContext()
    defaults = {a.name: perform_substitutions(context, a.default_value) for a in description.get_launch_arguments()}
    declared = {n.args[0].value for n in ast.walk(ast.parse(path.read_text()))
                if _call_name(n) == "DeclareLaunchArgument"}
    assert set(defaults) == declared
    schema = {p.name for p in PARAMS}
    for name, text in defaults.items():
        if name in schema:
            assert text == launch_argument_default(name), name
        elif name in ROS_OWN:
            assert text == ROS_OWN[name], name


# ---------------------------------------------------------------------------- the docs' prose
#: A parameter named in the docs with its default: `name` (default `value` ...), `name` (0.5 s), (50 Hz by default).
DEFAULT_MENTION = re.compile(r"`(?P<contact>contact\.<frame>\.)?(?P<name>[a-z_]+)`\s+\("
                             r"(?:default\s+`(?P<text>[^`]+)`|(?P<number>[0-9.]+)\s+(?:s|Hz)\b)")


def default_mentions(text: str) -> list[tuple[str, object]]:
    """``(parameter, the default the text gives it)`` for each mention of a parameter's default."""
    params = {p.name: p for p in PARAMS}
    contact = {p.name: p for p in CONTACT_PARAMS}
    found = []
    for m in DEFAULT_MENTION.finditer(text):
        if m["name"] in (contact if m["contact"] else params):
            value = float(m["number"]) if m["number"] else yaml.safe_load(m["text"])
            found.append((f"{m['contact'] or ''}{m['name']}", value))
    return found


def test_the_docs_give_each_parameter_the_schemas_default():
    """Where the docs' prose gives a parameter's default (docs/connecting-a-robot.md: the topics and
    timeouts), it is the schema's."""
    defaults = {p.name: p.default for p in PARAMS} | {f"contact.<frame>.{p.name}": p.default for p in CONTACT_PARAMS}
    pages = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
    mentions = {page.name: default_mentions(page.read_text()) for page in pages}
    assert len(mentions["connecting-a-robot.md"]) >= 5, mentions  # the check reads what it is for
    wrong = [(page, name, value, defaults[name]) for page, found in mentions.items() for name, value in found
             if value != defaults[name]]
    assert wrong == []


def test_a_wrong_default_in_the_docs_is_found():
    assert default_mentions("`base_timeout` (0.7 s) and `joint_states_topics` (default `[js]`)") == [
        ("base_timeout", 0.7), ("joint_states_topics", ["js"])]
