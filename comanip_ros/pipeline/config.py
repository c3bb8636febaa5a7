"""The parameters of the pipeline: one schema for the ROS node and the bag tools.

Parameter names are the node's ROS parameter names. A parameter file is the usual ROS 2 YAML
(``/**: {ros__parameters: {...}}``); nested keys flatten with dots, so ``contact: {left_sole_link:
{kind: surface}}`` is the parameter ``contact.left_sole_link.kind``. :func:`load_parameter_file`
reads such a file; :meth:`PipelineConfig.from_parameters` validates a flat ``{name: value}`` dict
and names the parameter in every error.
"""

from __future__ import annotations

import functools
import math
import re
from dataclasses import dataclass, field, replace
from typing import Any, Mapping, Optional

from ..core.feasible_set import FeasibleSet
from ..core.files import read_regular_file
from ..core.weighting import WEIGHTINGS
from ..feasible.wrench_cone import MAX_FACES, MIN_FACES
from ..exceptions import ComanipError


class ParameterError(ComanipError):
    """A parameter is unknown, of the wrong type or out of range."""


CONTACT_SOURCES = ("bool", "wrench", "always")
STALE_POLICIES = ("hold", "release")
BASE_SOURCES = ("auto", "odometry", "imu", "contacts", "level")
FEASIBLE_SETS = tuple(s.value for s in FeasibleSet)  # the parameter's texts
FRICTION_NORMALS = ("world", "x", "y", "z", "-x", "-y", "-z")
AXES = ("x", "y", "z")


@dataclass(frozen=True)
class Param:
    name: str
    default: Any
    description: str
    dynamic: bool = False  # changeable at run time
    range: Optional[tuple[float, float]] = None  # inclusive bounds of a number (of each value of a list)

    @property
    def full_description(self) -> str:
        """The description with the range, as ``ros2 param describe`` shows it."""
        if self.range is None:
            return self.description
        return f"{self.description} [{_bound(self.range[0])} .. {_bound(self.range[1])}]"


def _bound(x: float) -> str:
    return f"{x:g}"


# Ranges: what the computation and the node can represent and serve. A timer period is an int64 of
# nanoseconds (rates far below 0.01 Hz overflow it, rates far above 1 kHz spin a core), weights
# scale W^-1 (1e-308 or 1e308 leave double precision), and a marker larger than 1 m per m/s^2 is
# kilometres wide.
RATE_RANGE = (0.01, 100.0)
TIMEOUT_RANGE = (0.001, 3600.0)
WEIGHT_RANGE = (1e-9, 1e9)


#: Every top-level parameter (contacts add ``contact.<frame>.<key>``, see CONTACT_PARAMS).
PARAMS: tuple[Param, ...] = (
    Param("robot_description", "", "URDF XML of the robot (takes precedence over urdf_path and the topic)"),
    Param("urdf_path", "", "URDF file; 'package://example-robot-data/robots/...' is resolved too"),
    Param("robot_description_topic", "/robot_description",
          "std_msgs/String topic with the URDF (transient local, as robot_state_publisher); '' disables"),
    Param("floating_base", True, "the robot has a free-flying base (legged robots)"),
    Param("passive_joints", [""], "joints without actuator (excluded from the torques)"),
    Param("effort_limit_joints", [""], "joints whose URDF effort limit is overridden ..."),
    Param("effort_limit_values", [0.0], "... and the limits (N m or N), same order"),
    Param("weighting", "torque_limits", f"torque weighting: {', '.join(WEIGHTINGS)}", dynamic=True),
    Param("weights", [0.0], "diagonal of W for weighting 'diagonal': one value for every actuated joint, or one per "
          "actuated joint ([0.0]: unset)", dynamic=True, range=WEIGHT_RANGE),
    Param("joint_weights", [1.0], "Wq for 'joint_accelerations': one value (scalar) or nv values", dynamic=True,
          range=WEIGHT_RANGE),
    Param("contacts", [""], "contact frames; each has contact.<frame>.{kind,source,topic,...}"),
    Param("stale_policy", "hold", "a silent contact source: 'hold' its last state or 'release' the contact"),
    Param("joint_states_topics", ["joint_states"], "sensor_msgs/JointState topics, merged by joint name"),
    Param("joint_timeout", 0.5, "s: a joint not updated for longer is stale and the cycle is skipped",
          range=TIMEOUT_RANGE),
    Param("base_orientation", "auto",
          "base orientation source: auto (odometry, imu, contacts, level), odometry, imu, contacts, level"),
    Param("odometry_topic", "", "nav_msgs/Odometry with the base pose and twist; '' disables"),
    Param("imu_topic", "", "sensor_msgs/Imu on the base; '' disables"),
    Param("base_timeout", 0.5, "s: an odometry or IMU message older than this is not used", range=TIMEOUT_RANGE),
    Param("max_rate", 0.0, "Hz: evaluate at most this often (0: on every joint_states message)", dynamic=True,
          range=(0.0, 10000.0)),
    Param("frame_id", "", "frame of the outputs, a frame of the model (default: the URDF root link, the base)"),
    Param("marker_rate", 30.0, "Hz of ~/markers", dynamic=True, range=RATE_RANGE),
    Param("marker_scale", 0.002, "m of marker per m/s^2 of acceleration", dynamic=True, range=(1e-6, 1.0)),
    Param("diagnostics_rate", 1.0, "Hz of /diagnostics", dynamic=True, range=RATE_RANGE),
    Param("area_warn", 0.0, "(m/s^2)^2: horizontal area below this is WARN (0 disables)", dynamic=True,
          range=(0.0, 1e12)),
    Param("area_error", 0.0, "(m/s^2)^2: horizontal area below this is ERROR (0 disables)", dynamic=True,
          range=(0.0, 1e12)),
    Param("feasible_set", "none", "exact feasible set evaluated beside the ellipsoid: none, torque (the "
          "torque-limit zonotope, every cycle) or friction (torque limits and unilateral contacts with friction, "
          "at feasible_rate)", dynamic=True),
    Param("feasible_rate", 50.0, "Hz: the friction set's rate (the node computes it beside the evaluations)",
          dynamic=True, range=(0.1, 1000.0)),
    Param("guaranteed_acceleration_warn", 0.0, "m/s^2: guaranteed horizontal acceleration of the feasible set below "
          "this is WARN (0 disables)", dynamic=True, range=(0.0, 1e4)),
    Param("guaranteed_acceleration_error", 0.0, "m/s^2: guaranteed horizontal acceleration of the feasible set below "
          "this is ERROR (0 disables)", dynamic=True, range=(0.0, 1e4)),
)

CONTACT_PARAMS: tuple[Param, ...] = (
    Param("kind", "point", "point (3 rows) or surface (6 rows, a flat foot)"),
    Param("source", "always", "bool (std_msgs/Bool), wrench (geometry_msgs/WrenchStamped) or always"),
    Param("topic", "", "topic of the contact source"),
    Param("force_on", 30.0, "N: wrench source in contact above this normal force ...", range=(0.0, 1e6)),
    Param("force_off", 15.0, "N: ... and out of contact below this one (hysteresis)", range=(0.0, 1e6)),
    Param("normal_axis", "z", "axis of the wrench frame along the contact normal (x, y or z)"),
    Param("timeout", 0.25, "s: the source is stale after this long without a message", range=TIMEOUT_RANGE),
    Param("mu", 0.7, "friction coefficient (feasible_set friction)", range=(1e-3, 100.0)),
    Param("f_min", 0.0, "N: least normal force of the contact (feasible_set friction)", range=(0.0, 1e6)),
    Param("friction_normal", "world", "point contacts: the contact normal, world (z up) or an axis of the contact "
          "frame (x, y, z, -x, -y, -z)"),
    Param("pyramid_faces", 4, "point contacts: faces of the linearised friction cone", range=(MIN_FACES, MAX_FACES)),
    Param("sole_half_length", 0.1, "m: surface contacts: half the sole's length, along the frame's x",
          range=(1e-4, 10.0)),
    Param("sole_half_width", 0.05, "m: surface contacts: half the sole's width, along the frame's y",
          range=(1e-4, 10.0)),
    Param("sole_offset", [0.0, 0.0, 0.0], "m: surface contacts: the sole's centre in the contact frame (x, y, z)",
          range=(-10.0, 10.0)),
)

_PARAM_BY_NAME = {p.name: p for p in PARAMS}
_CONTACT_PARAM_BY_NAME = {p.name: p for p in CONTACT_PARAMS}
DYNAMIC = frozenset(p.name for p in PARAMS if p.dynamic)


@dataclass(frozen=True)
class ContactConfig:
    frame: str
    kind: str = "point"
    source: str = "always"
    topic: str = ""
    force_on: float = 30.0
    force_off: float = 15.0
    normal_axis: str = "z"
    timeout: float = 0.25
    mu: float = 0.7
    f_min: float = 0.0
    friction_normal: str = "world"
    pyramid_faces: int = 4
    sole_half_length: float = 0.1
    sole_half_width: float = 0.05
    sole_offset: tuple = (0.0, 0.0, 0.0)

    def friction(self):
        """The contact's :class:`~comanip_ros.feasible.wrench_cone.ContactFriction`."""
        from ..feasible.wrench_cone import ContactFriction

        normal_frame = "world" if self.friction_normal == "world" else "contact"
        axis = "z" if self.friction_normal == "world" else self.friction_normal
        return ContactFriction(mu=self.mu, f_min=self.f_min, normal_frame=normal_frame, normal_axis=axis,
                               faces=self.pyramid_faces, half_length=self.sole_half_length,
                               half_width=self.sole_half_width, sole_offset=self.sole_offset)


@dataclass(frozen=True)
class PipelineConfig:
    robot_description: str = ""
    urdf_path: str = ""
    robot_description_topic: str = "/robot_description"
    floating_base: bool = True
    passive_joints: tuple[str, ...] = ()
    effort_limits: Mapping[str, float] = field(default_factory=dict)
    weighting: str = "torque_limits"
    weights: tuple[float, ...] = ()
    joint_weights: tuple[float, ...] = (1.0,)
    contacts: tuple[ContactConfig, ...] = ()
    stale_policy: str = "hold"
    joint_states_topics: tuple[str, ...] = ("joint_states",)
    joint_timeout: float = 0.5
    base_orientation: str = "auto"
    odometry_topic: str = ""
    imu_topic: str = ""
    base_timeout: float = 0.5
    max_rate: float = 0.0
    frame_id: str = ""
    marker_rate: float = 30.0
    marker_scale: float = 0.002
    diagnostics_rate: float = 1.0
    area_warn: float = 0.0
    area_error: float = 0.0
    feasible_set: FeasibleSet = FeasibleSet.NONE
    feasible_rate: float = 50.0
    guaranteed_acceleration_warn: float = 0.0
    guaranteed_acceleration_error: float = 0.0

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_parameters(cls, params: Mapping[str, Any]) -> "PipelineConfig":
        """Validate a flat ``{parameter name: value}`` mapping (missing names take defaults)."""
        flat = flatten(params)
        contacts = check_contact_frames(flat.get("contacts", []))
        known = set(_PARAM_BY_NAME) | {f"contact.{f}.{p.name}" for f in contacts for p in CONTACT_PARAMS}
        unknown = sorted(k for k in flat if k not in known and k != "use_sim_time")
        if unknown:
            raise ParameterError(f"unknown parameter(s): {', '.join(unknown)}")
        get = lambda name: flat.get(name, _PARAM_BY_NAME[name].default)  # noqa: E731
        joints = _strings(get("effort_limit_joints"), "effort_limit_joints")
        values = _floats(get("effort_limit_values"), "effort_limit_values") if joints else ()
        if len(values) != len(joints):
            raise ParameterError(f"effort_limit_values has {len(values)} values for {len(joints)} effort_limit_joints")
        config = cls(
            robot_description=_string(get("robot_description"), "robot_description"),
            urdf_path=_string(get("urdf_path"), "urdf_path"),
            robot_description_topic=_string(get("robot_description_topic"), "robot_description_topic"),
            floating_base=_bool(get("floating_base"), "floating_base"),
            passive_joints=_strings(get("passive_joints"), "passive_joints"),
            effort_limits=dict(zip(joints, values)),
            contacts=tuple(_contact(frame, flat) for frame in contacts),
            stale_policy=_choice(get("stale_policy"), "stale_policy", STALE_POLICIES),
            joint_states_topics=_strings(get("joint_states_topics"), "joint_states_topics"),
            joint_timeout=_ranged(get("joint_timeout"), "joint_timeout"),
            base_orientation=_choice(get("base_orientation"), "base_orientation", BASE_SOURCES),
            odometry_topic=_string(get("odometry_topic"), "odometry_topic"),
            imu_topic=_string(get("imu_topic"), "imu_topic"),
            base_timeout=_ranged(get("base_timeout"), "base_timeout"),
            frame_id=_string(get("frame_id"), "frame_id"),
        )
        if not config.joint_states_topics:
            raise ParameterError("joint_states_topics: give at least one topic")
        repeated = sorted({t for t in config.joint_states_topics if config.joint_states_topics.count(t) > 1})
        if repeated:  # the node would take each message twice
            raise ParameterError(f"joint_states_topics: a topic is listed twice: {', '.join(map(repr, repeated))}")
        if config.base_orientation == "odometry" and not config.odometry_topic:
            raise ParameterError("base_orientation is 'odometry' but odometry_topic is empty")
        if config.base_orientation == "imu" and not config.imu_topic:
            raise ParameterError("base_orientation is 'imu' but imu_topic is empty")
        return config.with_dynamic({name: flat[name] for name in DYNAMIC if name in flat})

    def with_dynamic(self, changes: Mapping[str, Any]) -> "PipelineConfig":
        """A copy with run-time parameters changed, validated; :raises ParameterError: naming it."""
        values = {}
        for name, value in changes.items():
            if name not in DYNAMIC:
                raise ParameterError(f"parameter '{name}' cannot be changed at run time")
            if name == "weighting":
                values[name] = _choice(value, name, WEIGHTINGS)
            elif name == "feasible_set":
                values[name] = FeasibleSet(_choice(value, name, FEASIBLE_SETS))
            elif name in ("weights", "joint_weights"):
                floats = _floats(value, name)
                if name == "weights" and floats == (0.0,):
                    floats = ()  # the parameter files' spelling of "unset"
                lo, hi = _PARAM_BY_NAME[name].range
                bad = [x for x in floats if not lo <= x <= hi]  # NaN fails too
                if bad:
                    raise ParameterError(f"{name}: every value must be within [{lo:g}, {hi:g}]; got {_shown(bad[0])}")
                values[name] = floats
            else:  # a number: max_rate, marker_rate, marker_scale, diagnostics_rate, area_warn, area_error
                values[name] = _ranged(value, name)
        config = replace(self, **values)
        for kind in ("area", "guaranteed_acceleration"):
            warn, error = getattr(config, f"{kind}_warn"), getattr(config, f"{kind}_error")
            if warn and error and error > warn:
                raise ParameterError(f"{kind}_error ({error}) must not exceed {kind}_warn ({warn})")
        return config


def check_contact_frames(value) -> tuple[str, ...]:
    """The ``contacts`` parameter: frame names, each once (checked before the node declares the
    ``contact.<frame>.*`` parameters, which a repeated frame would declare twice)."""
    frames = _strings(value, "contacts")
    odd = [f for f in frames if "|" in f]
    if odd:  # the bag tools' CSV joins the frames in contact with '|'
        raise ParameterError(f"contacts: a frame name must not contain '|': {_shown(odd[0])}")
    repeated = sorted({f for f in frames if frames.count(f) > 1})
    if repeated:
        raise ParameterError(f"contacts: a frame is listed twice: {', '.join(map(repr, repeated))}")
    return frames


def flatten(params: Mapping[str, Any], prefix: str = "", _seen: tuple = ()) -> dict[str, Any]:
    """``{"contact": {"l": {"kind": "surface"}}}`` -> ``{"contact.l.kind": "surface"}``.
    :raises ParameterError: a mapping that contains itself (a recursive YAML alias)."""
    if id(params) in _seen:
        raise ParameterError(f"parameter '{prefix.rstrip('.')}' contains itself (a recursive YAML alias)")
    flat: dict[str, Any] = {}
    for key, value in params.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping):
            flat.update(flatten(value, name + ".", _seen + (id(params),)))
        else:
            if isinstance(value, list) and _contains_itself(value):
                raise ParameterError(f"parameter '{name}' contains itself (a recursive YAML alias)")
            flat[name] = value
    return flat


def _contains_itself(value: list, _seen: tuple = ()) -> bool:
    if id(value) in _seen:
        return True
    return any(isinstance(v, list) and _contains_itself(v, _seen + (id(value),)) for v in value)


#: The node's name: a parameter file's blocks for other nodes do not apply to it.
NODE_NAME = "comanip"


def load_parameter_file(path, node_name: str = NODE_NAME) -> dict[str, Any]:
    """The flat parameters a ROS 2 parameter YAML file gives the node ``node_name``.

    As ``ros2 run ... --params-file`` does, the blocks of every key that names the node (``comanip``,
    ``/comanip``, ``/ns/comanip``, wildcards ``/**``, ``/**/comanip``) apply, the wildcard ones
    first and more specific ones over them; blocks of other nodes are left out (with a warning
    naming them). :raises ParameterError: one line naming the file (and the line of a YAML error).
    """
    import yaml

    text = read_yaml_text(path, "parameter file", ParameterError)
    try:
        data = yaml.load(text, Loader=rcl_loader())  # noqa: S506 - a SafeLoader
    except yaml.YAMLError as exc:
        raise ParameterError(f"parameter file '{path}' is not valid YAML: {_yaml_error(exc)}") from exc
    except RecursionError:
        raise ParameterError(f"parameter file '{path}' nests too deeply") from None
    if not isinstance(data, Mapping):
        raise ParameterError(f"parameter file '{path}' must be a mapping of node names to 'ros__parameters'")
    blocks = list(_ros_parameter_blocks(data))
    if not blocks:
        raise ParameterError(f"parameter file '{path}' has no 'ros__parameters' block")
    ours = [(key, block) for key, block in blocks if _names_node(key, node_name)]
    others = [key for key, _ in blocks if not _names_node(key, node_name)]
    if not ours:
        raise ParameterError(f"parameter file '{path}' has no 'ros__parameters' block for node '{node_name}' "
                             f"(it has: {', '.join(others)})")
    if others:
        import logging

        logging.getLogger("comanip_ros").warning("parameter file '%s': blocks of other nodes left out: %s", path,
                                                 ", ".join(others))
    flat: dict[str, Any] = {}
    for key, block in sorted(ours, key=lambda kb: "*" not in kb[0]):  # wildcards first, stable otherwise
        if not isinstance(block, Mapping):
            raise ParameterError(f"parameter file '{path}': 'ros__parameters' of '{key}' must be a mapping, "
                                 f"got {type(block).__name__}")
        try:
            flat.update(flatten(block))
        except ParameterError as exc:
            raise ParameterError(f"parameter file '{path}': {exc}") from None
    return flat


def _ros_parameter_blocks(data: Mapping, prefix: str = "", depth: int = 0):
    """``(node key, ros__parameters value)`` of every block; nested namespaces join with '/'."""
    if depth > 16:
        return
    for key, value in data.items():
        key = str(key)
        if key == "ros__parameters":
            yield prefix or "/", value
        elif isinstance(value, Mapping):
            yield from _ros_parameter_blocks(value, f"{prefix}/{key.strip('/')}" if prefix else key, depth + 1)


def _names_node(key: str, node_name: str) -> bool:
    """Whether a parameter file's node key applies to ``node_name`` (in any namespace)."""
    import fnmatch

    last = key.rstrip("/").rsplit("/", 1)[-1]
    return last == node_name or key.strip("/") in ("**", "*") or (
        "*" in last and fnmatch.fnmatchcase(node_name, last)) or key.strip("/").endswith("**/" + node_name)


def _yaml_error(exc) -> str:
    """A YAML error on one line: the problem and where (line and column, 1-based)."""
    problem = getattr(exc, "problem", None) or getattr(exc, "context", None) or type(exc).__name__
    mark = getattr(exc, "problem_mark", None) or getattr(exc, "context_mark", None)
    where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
    return " ".join(f"{problem}{where}".split())


#: Bytes at most in a parameter or study file, far more than either needs: /dev/zero or a log given
#: by mistake would otherwise be read until the memory runs out.
MAX_YAML_FILE_BYTES = 8 * 2**20


def read_yaml_text(path, what: str, error: type = ParameterError, limit: int = MAX_YAML_FILE_BYTES) -> str:
    """The UTF-8 text of the file ``path`` (``what``: "parameter file", "study file", for the messages).

    What is not a regular file is refused before it is opened (a folder, a device such as /dev/zero,
    a FIFO, which would block until a writer came), and so is a file over ``limit`` bytes (no more
    than that is read, should it grow meanwhile; :func:`~comanip_ros.core.files.read_regular_file`).
    :raises error: one line naming the file.
    """
    data = read_regular_file(path, what, error, limit)
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise error(f"{what} '{path}' is not UTF-8 text (byte {exc.start})") from exc


# How rcl's parameter parser reads an unquoted YAML scalar: an integer if strtol (base 0: decimal,
# 0-octal, 0x-hex) reads all of it, else a double if strtod does. PyYAML's YAML 1.1 differs both
# ways: "2.5e3", "1e-3" and "1.0e300" are strings to it (its floats need a dot and a signed
# exponent), "1_000" and "1:30" integers. The node reads a file with rcl; the bag tools and the
# study read it with rcl_loader(), so that all of them take the same files.
_RCL_INT = re.compile(r"[-+]?(?:0[xX][0-9a-fA-F]+|0[0-7]*|[1-9][0-9]*)")
_RCL_FLOAT = re.compile(r"[-+]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][-+]?[0-9]+)?"
                        r"|[-+]?\.(?:inf|Inf|INF)|\.(?:nan|NaN|NAN)")
_INT64 = 2**63


def yaml_number(text: str):
    """The number an unquoted YAML scalar ``text`` is to rcl (an int, a float), or None if it is none.
    An integer beyond int64 is a float, as strtol gives way to strtod; beyond the double range the
    result is +-inf (where rcl keeps the text: :func:`rcl_loader` does)."""
    if _RCL_INT.fullmatch(text):
        sign, digits = (-1, text[1:]) if text[0] == "-" else (1, text.lstrip("+"))
        base = 16 if digits[:2] in ("0x", "0X") else 8 if digits[:1] == "0" and len(digits) > 1 else 10
        value = sign * int(digits, base)
        if -_INT64 <= value < _INT64:
            return value
        try:
            return float(value)
        except OverflowError:
            return sign * math.inf
    if _RCL_FLOAT.fullmatch(text):
        lowered = text.lower()
        if "inf" in lowered or "nan" in lowered:
            return float(lowered.replace(".", ""))
        return float(text)
    return None


@functools.lru_cache(maxsize=None)
def rcl_loader() -> type:
    """A PyYAML safe loader whose integers and floats are those of :func:`yaml_number`, on libyaml's
    parser when PyYAML has it (ten times faster: a 1 MB study file in 1 s, not 7). Made once: PyYAML
    is imported only when a file is read."""
    import yaml

    class RclLoader(getattr(yaml, "CSafeLoader", yaml.SafeLoader)):
        """The safe loader reading numbers as rcl does."""

    tags = ("tag:yaml.org,2002:int", "tag:yaml.org,2002:float")
    RclLoader.yaml_implicit_resolvers = {
        first: [(tag, regexp) for tag, regexp in resolvers if tag not in tags]
        for first, resolvers in yaml.SafeLoader.yaml_implicit_resolvers.items()}
    RclLoader.add_implicit_resolver(tags[0], re.compile(f"^(?:{_RCL_INT.pattern})$"), list("-+0123456789"))
    RclLoader.add_implicit_resolver(tags[1], re.compile(f"^(?:{_RCL_FLOAT.pattern})$"), list("-+0123456789."))

    def number(loader, node):
        text = loader.construct_scalar(node)
        value = yaml_number(text)
        if value is None or (math.isinf(value) and "inf" not in text.lower()):
            return text  # beyond the double range, strtod fails: rcl keeps the text (so does !!int on a word)
        return value

    for tag in tags:
        RclLoader.add_constructor(tag, number)
    return RclLoader


# ---------------------------------------------------------------------------- validators
def _contact(frame: str, flat: Mapping[str, Any]) -> ContactConfig:
    def get(key):
        default = next(p.default for p in CONTACT_PARAMS if p.name == key)
        return flat.get(f"contact.{frame}.{key}", default)

    name = f"contact.{frame}"
    from ..core.contacts import CONTACT_KINDS

    c = ContactConfig(
        frame=frame,
        kind=_choice(get("kind"), f"{name}.kind", CONTACT_KINDS),
        source=_choice(get("source"), f"{name}.source", CONTACT_SOURCES),
        topic=_string(get("topic"), f"{name}.topic"),
        force_on=_ranged(get("force_on"), f"{name}.force_on", _CONTACT_PARAM_BY_NAME["force_on"]),
        force_off=_ranged(get("force_off"), f"{name}.force_off", _CONTACT_PARAM_BY_NAME["force_off"]),
        normal_axis=_choice(get("normal_axis"), f"{name}.normal_axis", AXES),
        timeout=_ranged(get("timeout"), f"{name}.timeout", _CONTACT_PARAM_BY_NAME["timeout"]),
        mu=_ranged(get("mu"), f"{name}.mu", _CONTACT_PARAM_BY_NAME["mu"]),
        f_min=_ranged(get("f_min"), f"{name}.f_min", _CONTACT_PARAM_BY_NAME["f_min"]),
        friction_normal=_choice(get("friction_normal"), f"{name}.friction_normal", FRICTION_NORMALS),
        pyramid_faces=_integer(get("pyramid_faces"), f"{name}.pyramid_faces",
                               *_CONTACT_PARAM_BY_NAME["pyramid_faces"].range),
        sole_half_length=_ranged(get("sole_half_length"), f"{name}.sole_half_length",
                                 _CONTACT_PARAM_BY_NAME["sole_half_length"]),
        sole_half_width=_ranged(get("sole_half_width"), f"{name}.sole_half_width",
                                _CONTACT_PARAM_BY_NAME["sole_half_width"]),
        sole_offset=_vector3(get("sole_offset"), f"{name}.sole_offset"),
    )
    if c.source != "always" and not c.topic:
        raise ParameterError(f"{name}.topic: a '{c.source}' contact source needs a topic")
    if c.force_off >= c.force_on:
        raise ParameterError(f"{name}: force_off ({c.force_off}) must be below force_on ({c.force_on})")
    return c


def _string(value, name: str) -> str:
    if not isinstance(value, str):
        raise ParameterError(f"{name}: expected a string, got {_shown(value)}")
    return value


def _strings(value, name: str) -> tuple[str, ...]:
    if isinstance(value, str) or not isinstance(value, (list, tuple)):
        raise ParameterError(f"{name}: expected a list of strings, got {_shown(value)}")
    if not all(isinstance(v, str) for v in value):
        raise ParameterError(f"{name}: expected a list of strings, got {_shown(value)}")
    return tuple(v for v in value if v)  # [""]: an empty list (a string array's typed default; [] works too)


def _floats(value, name: str) -> tuple[float, ...]:
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        return (_float(value, name),)
    if not isinstance(value, (list, tuple)) or not all(isinstance(v, (int, float)) and not isinstance(v, bool)
                                                       for v in value):
        raise ParameterError(f"{name}: expected a list of numbers, got {_shown(value)}")
    return tuple(_float(v, f"{name}[{i}]") for i, v in enumerate(value))


def _float(value, name: str) -> float:
    """An int or a float as a float; :raises ParameterError: an integer beyond the float range
    (``float()`` raises OverflowError there: 10**400 in a parameter file crashed the node)."""
    try:
        return float(value)
    except OverflowError:
        raise ParameterError(f"{name}: {_shown(value)} is beyond the floating-point range (1.8e308)") from None


def _shown(value) -> str:
    """``value`` for a message, at most 80 characters; a large integer by its size (its digits say nothing
    more, and beyond 4,300 of them Python refuses to write them)."""
    if isinstance(value, int) and not isinstance(value, bool) and abs(value).bit_length() > 64:
        return f"an integer of about {'-' if value < 0 else ''}10^{math.log10(abs(value)):.0f}"
    try:
        text = repr(value)
    except ValueError:  # (a list holding such an integer)
        return f"a {type(value).__name__} holding an integer of over 4,300 digits"
    return text if len(text) <= 80 else text[:77] + "..."


def _number(value, name: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ParameterError(f"{name}: expected a finite number, got {_shown(value)}")
    x = _float(value, name)
    if not math.isfinite(x):
        raise ParameterError(f"{name}: expected a finite number, got {_shown(value)}")
    return x


def _ranged(value, name: str, param: Optional[Param] = None) -> float:
    """A finite number within the parameter's range (``param``: default, the top-level one ``name``)."""
    x = _number(value, name)
    lo, hi = (param or _PARAM_BY_NAME[name]).range
    if not lo <= x <= hi:
        raise ParameterError(f"{name}: must be within [{lo:g}, {hi:g}], got {_shown(value)}")
    return x


def _integer(value, name: str, lo: int, hi: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or not lo <= value <= hi:
        raise ParameterError(f"{name}: expected a whole number within [{lo}, {hi}], got {_shown(value)}")
    return value


def _vector3(value, name: str, bounds: tuple[float, float] = _CONTACT_PARAM_BY_NAME["sole_offset"].range
             ) -> tuple[float, float, float]:
    values = _floats(value, name)
    lo, hi = bounds
    if len(values) != 3 or not all(math.isfinite(x) and lo <= x <= hi for x in values):
        raise ParameterError(f"{name}: expected 3 finite numbers within [{lo:g}, {hi:g}] (m), got {_shown(value)}")
    return values


def _bool(value, name: str) -> bool:
    if not isinstance(value, bool):
        raise ParameterError(f"{name}: expected true or false, got {_shown(value)}")
    return value


def _choice(value, name: str, choices) -> str:
    if value not in choices:
        raise ParameterError(f"{name}: must be one of {', '.join(choices)}; got {_shown(value)}")
    return value
