"""The parameters of the pipeline: one schema for the ROS node and the bag tools.

Parameter names are the node's ROS parameter names. A parameter file is the usual ROS 2 YAML
(``/**: {ros__parameters: {...}}``); nested keys flatten with dots, so ``contact: {left_sole_link:
{kind: surface}}`` is the parameter ``contact.left_sole_link.kind``. :func:`load_parameter_file`
reads such a file; :meth:`PipelineConfig.from_parameters` validates a flat ``{name: value}`` dict
and names the parameter in every error.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import re
from dataclasses import dataclass, field, replace
from typing import Any, Callable, Mapping, Optional

from ..core.contacts import CONTACT_KINDS
from ..core.feasible_set import FeasibleSet
from ..core.files import read_regular_file
from ..core.weighting import WEIGHTINGS
from ..exceptions import ComanipError
from ..feasible.wrench_cone import AXES as NORMAL_AXES
from ..feasible.wrench_cone import MAX_FACES, MIN_FACES, ContactFriction


class ParameterError(ComanipError):
    """A parameter is unknown, of the wrong type or out of range."""


CONTACT_SOURCES = ("bool", "wrench", "always")
STALE_POLICIES = ("hold", "release")
BASE_SOURCES = ("auto", "odometry", "imu", "contacts", "level")
FEASIBLE_SETS = tuple(s.value for s in FeasibleSet)  # the parameter's texts
FRICTION_NORMALS = ("world",) + tuple(NORMAL_AXES)  # world z, or an axis of the contact frame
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

    @property
    def bounds(self) -> tuple[float, float]:
        """The range of a parameter that has one. :raises TypeError: one without (a slip in this module)."""
        if self.range is None:
            raise TypeError(f"parameter {self.name} has no range")
        return self.range


def _bound(x: float) -> str:
    return f"{x:g}"


# Ranges: what the computation and the node can represent and serve. A timer period is an int64 of
# nanoseconds (rates far below 0.01 Hz overflow it, rates far above 1 kHz spin a core), weights
# scale W^-1 (1e-308 or 1e308 leave double precision), and a marker larger than 1 m per m/s^2 is
# kilometres wide.
RATE_RANGE = (0.01, 100.0)
TIMEOUT_RANGE = (0.001, 3600.0)
WEIGHT_RANGE = (1e-9, 1e9)


def _one(value) -> tuple:
    return (value,)


def _only(value):
    return value


def _normal_fields(value: str) -> tuple[str, str]:
    """``friction_normal`` as ``(normal_frame, normal_axis)``: ``world`` is world z (a level floor), an
    axis is the contact frame's."""
    return ("world", "z") if value == "world" else ("contact", value)


def _normal_parameter(normal_frame: str, normal_axis: str) -> str:
    """``(normal_frame, normal_axis)`` as ``friction_normal`` (which has world z but no other world axis)."""
    if normal_frame == "world":
        if normal_axis != "z":
            raise ValueError(f"friction_normal has no world axis but z (got world {normal_axis})")
        return "world"
    return normal_axis


@dataclass(frozen=True)
class FrictionField:
    """One friction value under its three names: the node's parameter ``contact.<frame>.<parameter>``,
    the :class:`~comanip_ros.feasible.wrench_cone.ContactFriction` field(s) it sets, and the study
    file's key(s) (``friction:`` of a study, see ``docs/studies.md``). The names are interfaces: the
    table maps them, none is renamed."""

    parameter: str
    fields: tuple[str, ...]
    study_keys: tuple[str, ...]
    to_fields: Callable[[Any], tuple] = _one  # the parameter's value as the fields' values, in order
    to_parameter: Callable[..., Any] = _only  # the fields' values as the parameter's value


#: Every friction value of a contact; ContactFriction's field defaults are their defaults.
FRICTION_FIELDS: tuple[FrictionField, ...] = (
    FrictionField("mu", ("mu",), ("mu",)),
    FrictionField("f_min", ("f_min",), ("f_min",)),
    FrictionField("friction_normal", ("normal_frame", "normal_axis"), ("normal_frame", "normal_axis"),
                  _normal_fields, _normal_parameter),
    FrictionField("pyramid_faces", ("faces",), ("faces",)),
    FrictionField("sole_half_length", ("half_length",), ("half_length",)),
    FrictionField("sole_half_width", ("half_width",), ("half_width",)),
    FrictionField("sole_offset", ("sole_offset",), ("sole_offset",), to_parameter=list),  # (a ROS double array)
)
_FRICTION_FIELD_DEFAULTS = {f.name: f.default for f in dataclasses.fields(ContactFriction)}


def _friction_default(parameter: str) -> Any:
    """The default of the contact parameter ``parameter``: ContactFriction's, through FRICTION_FIELDS."""
    row = next(r for r in FRICTION_FIELDS if r.parameter == parameter)
    return row.to_parameter(*(_FRICTION_FIELD_DEFAULTS[f] for f in row.fields))


def contact_friction(values: Mapping[str, Any]) -> ContactFriction:
    """The ContactFriction of a contact's friction parameters ``{parameter: value}`` (the missing ones:
    ContactFriction's defaults). :raises ContactError: a value ContactFriction refuses."""
    fields: dict[str, Any] = {}
    for row in FRICTION_FIELDS:
        if row.parameter in values:
            fields.update(zip(row.fields, row.to_fields(values[row.parameter])))
    return ContactFriction(**fields)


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
    Param("mu", _friction_default("mu"), "friction coefficient (feasible_set friction)", range=(1e-3, 100.0)),
    Param("f_min", _friction_default("f_min"), "N: least normal force of the contact (feasible_set friction)",
          range=(0.0, 1e6)),
    Param("friction_normal", _friction_default("friction_normal"),
          "point contacts: the contact normal, world (z up) or an axis of the contact frame (x, y, z, -x, -y, -z)"),
    Param("pyramid_faces", _friction_default("pyramid_faces"), "point contacts: faces of the linearised friction cone",
          range=(MIN_FACES, MAX_FACES)),
    Param("sole_half_length", _friction_default("sole_half_length"),
          "m: surface contacts: half the sole's length, along the frame's x", range=(1e-4, 10.0)),
    Param("sole_half_width", _friction_default("sole_half_width"),
          "m: surface contacts: half the sole's width, along the frame's y", range=(1e-4, 10.0)),
    Param("sole_offset", _friction_default("sole_offset"),
          "m: surface contacts: the sole's centre in the contact frame (x, y, z)", range=(-10.0, 10.0)),
)

_PARAM_BY_NAME = {p.name: p for p in PARAMS}
_CONTACT_PARAM_BY_NAME = {p.name: p for p in CONTACT_PARAMS}
DYNAMIC = frozenset(p.name for p in PARAMS if p.dynamic)


def launch_argument_default(name: str) -> str:
    """The default of the top-level parameter ``name`` as the text of a launch argument that sets it
    (``ros2 launch comanip_ros demo.launch.py feasible_set:=torque``): the launch files read their
    defaults here rather than write them again. :raises TypeError: not a string parameter (a launch
    argument is text, which the node would take as a string parameter)."""
    default = _PARAM_BY_NAME[name].default
    if not isinstance(default, str):
        raise TypeError(f"parameter '{name}' is not a string: a launch argument would pass it as one")
    return default


# ---------------------------------------------------------------------------- validators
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
    lo, hi = (param or _PARAM_BY_NAME[name]).bounds
    if not lo <= x <= hi:
        raise ParameterError(f"{name}: must be within [{lo:g}, {hi:g}], got {_shown(value)}")
    return x


def _integer(value, name: str, lo: float, hi: float) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or not lo <= value <= hi:
        raise ParameterError(f"{name}: expected a whole number within [{lo}, {hi}], got {_shown(value)}")
    return value


def _vector3(value, name: str, bounds: tuple[float, float] = _CONTACT_PARAM_BY_NAME["sole_offset"].bounds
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


def _choices(choices: tuple[str, ...]) -> Callable[[Any, str], str]:
    return lambda value, name: _choice(value, name, choices)


def _weights(value, name: str) -> tuple[float, ...]:
    """``weights`` or ``joint_weights``: numbers within the parameter's range."""
    floats = _floats(value, name)
    if name == "weights" and floats == (0.0,):
        floats = ()  # the parameter files' spelling of "unset"
    lo, hi = _PARAM_BY_NAME[name].bounds
    bad = [x for x in floats if not lo <= x <= hi]  # NaN fails too
    if bad:
        raise ParameterError(f"{name}: every value must be within [{lo:g}, {hi:g}]; got {_shown(bad[0])}")
    return floats


def _effort_limits(joints_value, values_value) -> dict[str, float]:
    """``effort_limit_joints`` and ``effort_limit_values`` as ``{joint: limit}`` (N m or N)."""
    joints = _strings(joints_value, "effort_limit_joints")
    values = _floats(values_value, "effort_limit_values") if joints else ()
    if len(values) != len(joints):
        raise ParameterError(f"effort_limit_values has {len(values)} values for {len(joints)} effort_limit_joints")
    return dict(zip(joints, values))


#: How each top-level parameter is read into its PipelineConfig field (but the effort limits, two
#: parameters, and the contacts): ``read(value, name) -> field value``, :raises ParameterError:.
_READ: dict[str, Callable[[Any, str], Any]] = {
    "robot_description": _string,
    "urdf_path": _string,
    "robot_description_topic": _string,
    "floating_base": _bool,
    "passive_joints": _strings,
    "weighting": _choices(WEIGHTINGS),
    "weights": _weights,
    "joint_weights": _weights,
    "stale_policy": _choices(STALE_POLICIES),
    "joint_states_topics": _strings,
    "joint_timeout": _ranged,
    "base_orientation": _choices(BASE_SOURCES),
    "odometry_topic": _string,
    "imu_topic": _string,
    "base_timeout": _ranged,
    "max_rate": _ranged,
    "frame_id": _string,
    "marker_rate": _ranged,
    "marker_scale": _ranged,
    "diagnostics_rate": _ranged,
    "area_warn": _ranged,
    "area_error": _ranged,
    "feasible_set": lambda value, name: FeasibleSet(_choice(value, name, FEASIBLE_SETS)),
    "feasible_rate": _ranged,
    "guaranteed_acceleration_warn": _ranged,
    "guaranteed_acceleration_error": _ranged,
}


def _ranged_contact(key: str) -> Callable[[Any, str], float]:
    return lambda value, name: _ranged(value, name, _CONTACT_PARAM_BY_NAME[key])


#: How each contact parameter is read into its ContactConfig field, in CONTACT_PARAMS's order (the
#: order of the checks: the first bad one is named).
_CONTACT_READ: dict[str, Callable[[Any, str], Any]] = {
    "kind": _choices(CONTACT_KINDS),
    "source": _choices(CONTACT_SOURCES),
    "topic": _string,
    "force_on": _ranged_contact("force_on"),
    "force_off": _ranged_contact("force_off"),
    "normal_axis": _choices(AXES),
    "timeout": _ranged_contact("timeout"),
    "mu": _ranged_contact("mu"),
    "f_min": _ranged_contact("f_min"),
    "friction_normal": _choices(FRICTION_NORMALS),
    "pyramid_faces": lambda value, name: _integer(value, name, *_CONTACT_PARAM_BY_NAME["pyramid_faces"].bounds),
    "sole_half_length": _ranged_contact("sole_half_length"),
    "sole_half_width": _ranged_contact("sole_half_width"),
    "sole_offset": _vector3,
}


def _default(name: str) -> Any:
    """The PipelineConfig field default of the parameter ``name``: the schema's default, read."""
    return _READ[name](_PARAM_BY_NAME[name].default, name)


def _contact_default(key: str) -> Any:
    """The ContactConfig field default of ``contact.<frame>.<key>``: the schema's default, read."""
    return _CONTACT_READ[key](_CONTACT_PARAM_BY_NAME[key].default, f"contact.<frame>.{key}")


@dataclass(frozen=True)
class ContactConfig:
    """One contact's ``contact.<frame>.*`` parameters, read (the defaults: CONTACT_PARAMS's)."""

    frame: str
    kind: str = _contact_default("kind")
    source: str = _contact_default("source")
    topic: str = _contact_default("topic")
    force_on: float = _contact_default("force_on")
    force_off: float = _contact_default("force_off")
    normal_axis: str = _contact_default("normal_axis")
    timeout: float = _contact_default("timeout")
    mu: float = _contact_default("mu")
    f_min: float = _contact_default("f_min")
    friction_normal: str = _contact_default("friction_normal")
    pyramid_faces: int = _contact_default("pyramid_faces")
    sole_half_length: float = _contact_default("sole_half_length")
    sole_half_width: float = _contact_default("sole_half_width")
    sole_offset: tuple = _contact_default("sole_offset")

    def friction(self) -> ContactFriction:
        """The contact's :class:`~comanip_ros.feasible.wrench_cone.ContactFriction` (FRICTION_FIELDS)."""
        return contact_friction({row.parameter: getattr(self, row.parameter) for row in FRICTION_FIELDS})


@dataclass(frozen=True)
class PipelineConfig:
    """The parameters, read (the defaults: PARAMS's, read as :meth:`from_parameters` reads a value)."""

    robot_description: str = _default("robot_description")
    urdf_path: str = _default("urdf_path")
    robot_description_topic: str = _default("robot_description_topic")
    floating_base: bool = _default("floating_base")
    passive_joints: tuple[str, ...] = _default("passive_joints")
    effort_limits: Mapping[str, float] = field(default_factory=lambda: _effort_limits(
        _PARAM_BY_NAME["effort_limit_joints"].default, _PARAM_BY_NAME["effort_limit_values"].default))
    weighting: str = _default("weighting")
    weights: tuple[float, ...] = _default("weights")
    joint_weights: tuple[float, ...] = _default("joint_weights")
    contacts: tuple[ContactConfig, ...] = tuple(ContactConfig(f) for f in check_contact_frames(
        _PARAM_BY_NAME["contacts"].default))
    stale_policy: str = _default("stale_policy")
    joint_states_topics: tuple[str, ...] = _default("joint_states_topics")
    joint_timeout: float = _default("joint_timeout")
    base_orientation: str = _default("base_orientation")
    odometry_topic: str = _default("odometry_topic")
    imu_topic: str = _default("imu_topic")
    base_timeout: float = _default("base_timeout")
    max_rate: float = _default("max_rate")
    frame_id: str = _default("frame_id")
    marker_rate: float = _default("marker_rate")
    marker_scale: float = _default("marker_scale")
    diagnostics_rate: float = _default("diagnostics_rate")
    area_warn: float = _default("area_warn")
    area_error: float = _default("area_error")
    feasible_set: FeasibleSet = _default("feasible_set")
    feasible_rate: float = _default("feasible_rate")
    guaranteed_acceleration_warn: float = _default("guaranteed_acceleration_warn")
    guaranteed_acceleration_error: float = _default("guaranteed_acceleration_error")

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
        config = cls(
            effort_limits=_effort_limits(get("effort_limit_joints"), get("effort_limit_values")),
            **{name: read(get(name), name) for name, read in _READ.items() if name not in DYNAMIC},
            contacts=tuple(_contact(frame, flat) for frame in contacts),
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
            values[name] = _READ[name](value, name)
        config = replace(self, **values)
        for kind in ("area", "guaranteed_acceleration"):
            warn, error = getattr(config, f"{kind}_warn"), getattr(config, f"{kind}_error")
            if warn and error and error > warn:
                raise ParameterError(f"{kind}_error ({error}) must not exceed {kind}_warn ({warn})")
        return config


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

    safe_loader: Any = getattr(yaml, "CSafeLoader", yaml.SafeLoader)  # (a class of its own library's)

    class RclLoader(safe_loader):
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


# ---------------------------------------------------------------------------- contacts
def _contact(frame: str, flat: Mapping[str, Any]) -> ContactConfig:
    name = f"contact.{frame}"
    c = ContactConfig(frame=frame, **{
        key: read(flat.get(f"{name}.{key}", _CONTACT_PARAM_BY_NAME[key].default), f"{name}.{key}")
        for key, read in _CONTACT_READ.items()})
    if c.source != "always" and not c.topic:
        raise ParameterError(f"{name}.topic: a '{c.source}' contact source needs a topic")
    if c.force_off >= c.force_on:
        raise ParameterError(f"{name}: force_off ({c.force_off}) must be below force_on ({c.force_on})")
    return c
