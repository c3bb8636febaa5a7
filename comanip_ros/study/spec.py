"""The study file: parsing and validating its structure and values (no robot model needed).

A study is a YAML file (or the same structure as a dict). Every key is checked: an unknown key, a
value of the wrong type or out of range, an empty sweep stop the study with one line naming the
place in the file (``sweep[1].values``) and the culprit. Names of joints, links and frames are
checked against the robot model later, when the cases are made (:mod:`.cases`).

Top-level keys (``robot`` required, one of ``postures`` and ``sweep`` required, both allowed)::

    name: talos_knee_bend          # the study's name (default: the file's stem, else "study")
    robot: talos                   # a preset (comanip_ros.core.robots.PRESETS), or a mapping:
    #   {preset: talos, contacts: ..., effort_limits: ..., standing: ...}
    #   {urdf: my_robot.urdf, floating_base: true, passive_joints: [...], effort_limits: {joint: N m},
    #    gravity: [0, 0, -9.81], contacts: ..., standing: {joint: value}}
    #   {planar: 5, contacts: [tip], effort_limits: ..., gravity: ...}   # the paper's chains
    weighting: torque_limits       # or {name: joint_accelerations, joint_weights: 1.0}
                                   #    or {name: diagonal, weights: [...]}
    angles: rad                    # unit of revolute joint values in this file: rad (default) or deg
    clip: false                    # clip joint values to the URDF limits (default: warn and evaluate as given)
    friction: false                # true, or ContactFriction fields {mu, f_min, faces, half_length, half_width,
                                   # sole_offset, normal_axis, normal_frame, frames: {frame: {fields}}}
    ground_tolerance: 0.005        # m: a contact frame whose height above the lowest changed more is off the ground
    tilt_tolerance: 0.02           # rad: a surface contact whose normal turned more is off the ground
    postures:                      # named postures: joint values (the rest standing)
      straight: {leg_left_4_joint: 0.0}
    sweep:                         # one or two axes (with postures: one)
      - joints: {leg_left_4_joint: 1.0, leg_left_3_joint: -0.5}   # or joint: NAME, or joints: [NAME, ...]
        name: knee                 # the parameter's column (default: the joint, the kind, or contact_set)
        from: 0.0                  # a range: from, to, steps ...
        to: 2.4
        steps: 13
      - torque_scale: all          # or [joint, ...]; values: scales of the effort limits (1e-6 .. 1e6)
        values: [1.0, 0.5]         # ... or a list of values
      - mass_scale: [link, ...]    # scales of the links' masses and inertias
        values: [1.0, 2.0]
      - contacts:                  # named contact sets
          double: {left_sole_link: surface, right_sole_link: surface}
          left: {left_sole_link: surface}

A joint group's parameter ``p`` sets each joint to ``coefficient * p`` (a list of joints: coefficient 1).
Contacts are a mapping ``{frame: point|surface}`` or a list of frame names (point contacts) and
one-entry mappings ``{frame: kind}``.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping, Optional, Union

import numpy as np

from ..core.contacts import CONTACT_KINDS, Contact
from ..core.weighting import Weighting
from ..exceptions import ComanipError, ModelError
from ..feasible.wrench_cone import MAX_FACES, MIN_FACES, ContactFriction
from ..pipeline.config import FRICTION_FIELDS, rcl_loader, read_yaml_text, yaml_number

#: Axes at most in one study (postures count as one): a curve, or a heat map for two.
MAX_AXES = 2
#: Cases at most in one study (the product of the axes' values).
MAX_CASES = 10_000
#: Default tolerances of the ground check (:mod:`.cases`).
GROUND_TOLERANCE = 0.005  # m
TILT_TOLERANCE = 0.02  # rad, about 1.1 degrees

#: m/s^2: a larger gravity component is a mistake (torques of 1e300 N m overflow the sets).
MAX_GRAVITY = 1e3
#: The friction pyramid's faces, as the node's ``pyramid_faces`` takes them (10**400 faces crashed).
FRICTION_FACES = (MIN_FACES, MAX_FACES)

#: The kinds of sweep axes and whether their values are numbers.
AXIS_KINDS = {"joint": True, "joints": True, "torque_scale": True, "mass_scale": True, "contacts": False}

_TOP_KEYS = ("name", "robot", "weighting", "angles", "clip", "friction", "ground_tolerance", "tilt_tolerance",
             "postures", "sweep")
_ROBOT_KEYS = ("preset", "urdf", "planar", "floating_base", "passive_joints", "effort_limits", "gravity", "contacts",
               "standing")
_RANGE_KEYS = ("name", "from", "to", "steps", "values")
#: The friction keys of a study file and the ContactFriction field each sets (pipeline/config.py FRICTION_FIELDS).
_FRICTION_FIELD_OF = {key: name for row in FRICTION_FIELDS for key, name in zip(row.study_keys, row.fields)}
_FRICTION_KEYS = tuple(_FRICTION_FIELD_OF)
#: The keys whose values are numbers (ContactFriction's float fields).
_FRICTION_NUMBERS = tuple(key for key, name in _FRICTION_FIELD_OF.items()
                          if isinstance(ContactFriction.__dataclass_fields__[name].default, float))


class StudyError(ComanipError):
    """A study cannot be run: its file, its values or what they name in the robot model."""


class StudySpecError(StudyError):
    """A study file is unreadable, or a key or value in it is wrong (named with its place in the file)."""


class EmptySweepError(StudySpecError):
    """A sweep axis or the postures have no value: the study would have no case."""


class UnknownNameError(StudySpecError):
    """A joint, link or frame named in the study is not in the robot model (or not of the right kind)."""


class StudyRobotError(StudySpecError, ModelError):
    """The study's robot cannot be loaded or set up as the file says: a :class:`ModelError` (an unknown
    preset, an unreadable URDF, an effort limit the model refuses) with its place in the file."""


class StudyWarning(UserWarning):
    """Something the study evaluated as asked but that the user should know: joint values beyond the
    URDF limits (use ``clip``), effort limits that look like placeholders."""


@dataclass(frozen=True)
class RobotSpec:
    """Which robot, and how it is set up (the values as in the file; names checked later).

    - ``preset``, ``urdf`` (a path, relative to the study file) or ``planar`` (links of the paper's chain):
      exactly one is set.
    - ``floating_base`` (URDF only, default True, which None stands for; None for a preset or a planar
      chain, whose own it is), ``passive_joints``, ``effort_limits`` (N m or N, overrides), ``gravity``
      (m/s^2; URDF and planar), ``contacts`` (None: the preset's, else none),
      ``standing`` (joint values in the study's angle unit that replace those of the standing posture).
    """

    preset: Optional[str] = None
    urdf: Optional[Path] = None
    planar: Optional[int] = None
    floating_base: Optional[bool] = None
    passive_joints: tuple = ()
    effort_limits: Mapping[str, float] = field(default_factory=dict)
    gravity: Optional[tuple] = None
    contacts: Optional[tuple] = None
    standing: Mapping[str, float] = field(default_factory=dict)

    @property
    def description(self) -> str:
        if self.preset:
            return self.preset
        if self.planar:
            return f"planar chain of {self.planar} links"
        return str(self.urdf)


@dataclass(frozen=True)
class Axis:
    """One axis of the study: the values it takes and what each one changes.

    - ``kind``: ``"joints"`` (values: the group's parameter, rad or m, or deg with ``angles: deg``),
      ``"torque_scale"`` and ``"mass_scale"`` (values: dimensionless scales), ``"contacts"`` and
      ``"postures"`` (values: the names of the sets).
    - ``name``: the parameter's column in the table; ``where``: its place in the file, for messages.
    - ``values``: floats for the numeric kinds, names for the others.
    - ``targets``: joints -> coefficient (``joints``), joint names or None for every actuated joint
      (``torque_scale``), link names (``mass_scale``); ``settings``: for ``contacts`` the contact tuple of
      each value, for ``postures`` the joint values of each.
    """

    kind: str
    name: str
    where: str
    values: tuple
    targets: Any = None
    settings: tuple = ()

    @property
    def numeric(self) -> bool:
        return self.kind in ("joints", "torque_scale", "mass_scale")

    def value_labels(self) -> tuple:
        """Each value as the case labels write it: a name as it is, a number as ``:g`` writes it unless
        two of the axis's numbers would read alike (1 and 1.0000001), then with the digits that tell
        them apart."""
        if not self.numeric:
            return tuple(self.values)
        for digits in range(6, 17):
            texts = tuple(f"{x:.{digits}g}" for x in self.values)
            if len(set(texts)) == len(texts):
                return texts
        return tuple(repr(x) for x in self.values)  # (17 digits: distinct floats always read apart)


@dataclass(frozen=True)
class FrictionSpec:
    """The friction set's contact description: ``default`` for every contact, ``frames`` per frame."""

    default: ContactFriction
    frames: Mapping[str, ContactFriction] = field(default_factory=dict)

    def for_contacts(self, contacts: tuple) -> tuple:
        return tuple(self.frames.get(c.frame, self.default) for c in contacts)


@dataclass(frozen=True)
class StudySpec:
    """A parsed study file (see the module docstring for the keys)."""

    name: str
    robot: RobotSpec
    weighting: Weighting
    axes: tuple
    angles: str = "rad"
    clip: bool = False
    friction: Optional[FrictionSpec] = None
    ground_tolerance: float = GROUND_TOLERANCE
    tilt_tolerance: float = TILT_TOLERANCE
    source: Optional[Path] = None  # the study file, when read from one

    @property
    def case_count(self) -> int:
        return math.prod(len(a.values) for a in self.axes)

    @property
    def angle_factor(self) -> float:
        """rad per unit of the file's revolute joint values."""
        return math.pi / 180.0 if self.angles == "deg" else 1.0


# ---------------------------------------------------------------------------------------------- loading
def load_spec(spec: Union[Mapping, str, Path], clip: Optional[bool] = None) -> StudySpec:
    """The :class:`StudySpec` of a study file (a path to YAML) or of a dict of the same structure.

    :param clip: overrides the file's ``clip`` when not None.
    :raises StudySpecError: an unreadable file, bad YAML (with its line), an unknown key, a bad value,
        :class:`EmptySweepError` for an empty sweep.
    """
    source = None
    if isinstance(spec, (str, Path)):
        source = Path(spec)
        data = _read_yaml(source)
        default_name = source.stem
    elif isinstance(spec, Mapping):
        data = spec
        default_name = "study"
    else:
        raise StudySpecError(f"a study is a YAML file's path or a dict, not {type(spec).__name__}")
    return parse_spec(data, source=source, default_name=default_name, clip=clip)


def _read_yaml(path: Path) -> Mapping:
    """The study file's mapping: a regular file of bounded size, numbers read as the node's parameter
    files are (``1e-3`` is a number; :func:`~comanip_ros.pipeline.config.rcl_loader`)."""
    import yaml

    text = read_yaml_text(path, "study file", StudySpecError)

    loader: Any = rcl_loader()  # (a class made at run time)

    class _UniqueKeys(loader):
        """The loader refusing a key given twice in one mapping (YAML keeps the last silently)."""

    def mapping(loader, node, deep=False):
        seen = set()
        for key_node, _ in node.value:
            if isinstance(key_node, yaml.ScalarNode) and key_node.tag != "tag:yaml.org,2002:merge":
                key = loader.construct_object(key_node)  # as YAML reads it: '1' and 1 differ, yes and true do not
                if key in seen:
                    raise yaml.constructor.ConstructorError(None, None, f"the key '{key_node.value}' is given twice",
                                                            key_node.start_mark)
                seen.add(key)
        return yaml.SafeLoader.construct_mapping(loader, node, deep)

    _UniqueKeys.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, mapping)
    try:
        data = yaml.load(text, Loader=_UniqueKeys)  # noqa: S506 - a SafeLoader
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" line {mark.line + 1} column {mark.column + 1}" if mark is not None else ""
        problem = getattr(exc, "problem", None) or str(exc)
        raise StudySpecError(f"study file '{path}'{where}: not valid YAML: {problem}") from None
    except RecursionError:  # (PyYAML without libyaml, whose parser bounds the depth itself)
        raise StudySpecError(f"study file '{path}' nests too deeply") from None
    if not isinstance(data, Mapping):
        raise StudySpecError(f"study file '{path}' must hold a mapping of keys (name, robot, sweep ...), "
                             f"not {type(data).__name__}")
    return data


def parse_spec(data: Mapping, *, source: Optional[Path] = None, default_name: str = "study",
               clip: Optional[bool] = None) -> StudySpec:
    """The :class:`StudySpec` of the study's mapping ``data`` (see :func:`load_spec`)."""
    clip = clip_argument(clip)
    try:
        return _parse(data, source, default_name, clip)
    except StudySpecError as exc:
        raise located(exc, source) from None


def clip_argument(clip) -> Optional[bool]:
    """The ``clip=`` argument of the Python calls: True, False or None (as the file says).
    :raises StudySpecError: anything else (``bool("no")`` would have clipped)."""
    if clip is None or isinstance(clip, (bool, np.bool_)):
        return None if clip is None else bool(clip)
    raise StudySpecError(f"study: clip must be True, False or None (as the file says), got {_short(clip)}")


def located(error: StudySpecError, source: Optional[Path]) -> StudySpecError:
    """The same error with the study (its file, when there is one) named first: ``study 'x.yaml': ...``."""
    prefix = f"study '{source}': " if source is not None else "study: "
    return type(error)(prefix + str(error))


def _parse(data: Mapping, source: Optional[Path], default_name: str, clip: Optional[bool]) -> StudySpec:
    _check_keys(data, _TOP_KEYS, "")
    if "robot" not in data:
        raise StudySpecError("'robot' is missing: a preset name, or {urdf: ...} or {planar: N}")
    name = data.get("name", default_name)
    if not isinstance(name, str) or not name.strip() or any(c in name for c in "/\\\n\0"):
        raise StudySpecError(f"name: must be a plain non-empty name, got {name!r}")
    angles = data.get("angles", "rad")
    if angles not in ("rad", "deg"):
        raise StudySpecError(f"angles: must be 'rad' or 'deg', got {angles!r}")
    base = source.parent if source is not None else Path.cwd()
    robot = _robot(data["robot"], base)
    weighting = _weighting(data.get("weighting", "torque_limits"))
    file_clip = _flag(data.get("clip", False), "clip")
    friction = _friction(data.get("friction", False))
    ground = _number(data.get("ground_tolerance", GROUND_TOLERANCE), "ground_tolerance", positive=True)
    tilt = _number(data.get("tilt_tolerance", TILT_TOLERANCE), "tilt_tolerance", positive=True)
    axes = []
    if "postures" in data:
        axes.append(_postures(data["postures"]))
    if "sweep" in data:
        sweep = data["sweep"]
        if isinstance(sweep, Mapping):  # one axis may be given without the list
            sweep = [sweep]
        if not isinstance(sweep, list):
            raise StudySpecError(f"sweep: must be a list of axes (at most {MAX_AXES}), got {_short(sweep)}")
        if not sweep:
            raise EmptySweepError("sweep: is empty (give one or two axes)")
        axes.extend(_axis(item, f"sweep[{i}]") for i, item in enumerate(sweep))
    if not axes:
        raise StudySpecError("nothing to compare: give 'postures' or a 'sweep'")
    if len(axes) > MAX_AXES:
        raise StudySpecError(f"{len(axes)} axes ({', '.join(a.where for a in axes)}): a study has at most "
                             f"{MAX_AXES} (postures count as one)")
    names = [a.name for a in axes]
    for a in axes:
        if names.count(a.name) > 1:
            raise StudySpecError(f"{a.where}.name: '{a.name}' names two axes; give each its own name")
        if a.name in RESERVED_COLUMNS:
            raise StudySpecError(f"{a.where}.name: '{a.name}' is a column of the results; choose another name")
    count = math.prod(len(a.values) for a in axes)
    if count > MAX_CASES:
        raise StudySpecError(f"{' x '.join(str(len(a.values)) for a in axes)} = {count} cases: at most {MAX_CASES}")
    return StudySpec(name=name.strip(), robot=robot, weighting=weighting, axes=tuple(axes), angles=angles,
                     clip=file_clip if clip is None else clip, friction=friction, ground_tolerance=ground,
                     tilt_tolerance=tilt, source=source)


#: Columns of the results table (:mod:`.evaluate`) that a parameter may not be named after.
RESERVED_COLUMNS = frozenset((
    "case", "label", "contacts", "q", "r1", "r2", "r3", "horizontal_area", "volume", "center_x", "center_y",
    "center_z", "com_x", "com_y", "com_z", "torque_horizontal_area", "torque_guaranteed_acceleration",
    "torque_level_cut_area", "torque_level_cut_guaranteed_acceleration", "torque_volume", "s_in", "s_out",
    "friction_horizontal_area", "friction_guaranteed_acceleration", "friction_empty", "friction_most_violated",
    "off_ground", "lift", "tilt", "out_of_limits", *(f"axis{i}_{c}" for i in (1, 2, 3) for c in "xyz"),
))


# ---------------------------------------------------------------------------------------------- parts
def _robot(value, base: Path) -> RobotSpec:
    if isinstance(value, str):
        return RobotSpec(preset=value)
    if not isinstance(value, Mapping):
        raise StudySpecError(f"robot: must be a preset name or a mapping (preset:, urdf: or planar:), "
                             f"got {_short(value)}")
    _check_keys(value, _ROBOT_KEYS, "robot")
    sources = [k for k in ("preset", "urdf", "planar") if k in value]
    if len(sources) != 1:
        raise StudySpecError(f"robot: give exactly one of preset, urdf and planar (got {', '.join(sources) or 'none'})")
    kind = sources[0]
    preset = urdf = planar = None
    if kind == "preset":
        preset = value["preset"]
        if not isinstance(preset, str):
            raise StudySpecError(f"robot.preset: must be a preset name, got {_short(preset)}")
        for key in ("floating_base", "passive_joints", "gravity"):
            if key in value:
                raise StudySpecError(f"robot.{key}: is the preset's; use urdf: for another set-up")
    elif kind == "urdf":
        if not isinstance(value["urdf"], str) or not value["urdf"].strip():
            raise StudySpecError(f"robot.urdf: must be a file path, got {_short(value['urdf'])}")
        urdf = Path(value["urdf"]).expanduser()
        if not urdf.is_absolute():
            urdf = base / urdf
    else:
        planar = value["planar"]
        if isinstance(planar, bool) or not isinstance(planar, int) or not 2 <= planar <= 50:
            raise StudySpecError(f"robot.planar: must be the number of links, 2 to 50, got {_short(planar)}")
        for key in ("floating_base", "passive_joints"):
            if key in value:
                raise StudySpecError(f"robot.{key}: the planar chain's base is fixed and its first joint passive")
    floating = _flag(value.get("floating_base", True), "robot.floating_base")
    passive = _name_list(value.get("passive_joints", []), "robot.passive_joints")
    efforts = _number_map(value.get("effort_limits", {}), "robot.effort_limits", positive=True)
    gravity = None
    if "gravity" in value:
        g = value["gravity"]
        if not isinstance(g, list) or len(g) != 3:
            raise StudySpecError(f"robot.gravity: must be 3 numbers (m/s^2, world frame), got {_short(g)}")
        gravity = tuple(_number(x, f"robot.gravity[{i}]") for i, x in enumerate(g))
        for i, x in enumerate(gravity):  # (-1e300 overflowed the zonotope into -inf without an error)
            if abs(x) > MAX_GRAVITY:
                raise StudySpecError(f"robot.gravity[{i}]: {x:g} m/s^2 is beyond {MAX_GRAVITY:g} (a hundred g)")
    contacts = _contacts(value["contacts"], "robot.contacts") if "contacts" in value else None
    standing = _number_map(value.get("standing", {}), "robot.standing")
    return RobotSpec(preset=preset, urdf=urdf, planar=planar, floating_base=floating if kind == "urdf" else None,
                     passive_joints=passive, effort_limits=efforts, gravity=gravity, contacts=contacts,
                     standing=standing)


def _weighting(value) -> Weighting:
    if isinstance(value, str):
        return _make_weighting(value, None, None)
    if not isinstance(value, Mapping):
        raise StudySpecError(f"weighting: must be a name or {{name: ..., weights: ..., joint_weights: ...}}, "
                             f"got {_short(value)}")
    _check_keys(value, ("name", "weights", "joint_weights"), "weighting")
    if "name" not in value:
        raise StudySpecError("weighting.name: is missing")
    return _make_weighting(value["name"], value.get("weights"), value.get("joint_weights"))


def _make_weighting(name, weights, joint_weights) -> Weighting:
    from ..exceptions import WeightingError

    try:
        return Weighting(name, weights=weights, joint_weights=joint_weights)
    except WeightingError as exc:
        raise StudySpecError(f"weighting: {exc}") from None


def _friction(value) -> Optional[FrictionSpec]:
    if value is False or value is None:
        return None
    if value is True:
        return FrictionSpec(ContactFriction())
    if not isinstance(value, Mapping):
        raise StudySpecError(f"friction: must be true, false or ContactFriction fields, got {_short(value)}")
    _check_keys(value, _FRICTION_KEYS + ("frames",), "friction")
    common = {k: v for k, v in value.items() if k != "frames"}
    default = _contact_friction(common, "friction")
    frames = {}
    per_frame = value.get("frames", {})
    if not isinstance(per_frame, Mapping):
        raise StudySpecError(f"friction.frames: must map contact frames to ContactFriction fields, "
                             f"got {_short(per_frame)}")
    for frame, fields in per_frame.items():
        where = f"friction.frames.{frame}"
        if not isinstance(fields, Mapping):
            raise StudySpecError(f"{where}: must be ContactFriction fields, got {_short(fields)}")
        _check_keys(fields, _FRICTION_KEYS, where)
        frames[str(frame)] = _contact_friction({**common, **fields}, where)
    return FrictionSpec(default, frames)


def _contact_friction(fields: Mapping, where: str) -> ContactFriction:
    values = dict(fields)
    for key in _FRICTION_NUMBERS:
        if key in values:
            values[key] = _number(values[key], f"{where}.{key}")
    if "faces" in values:
        faces, (low, high) = values["faces"], FRICTION_FACES
        if isinstance(faces, bool) or not isinstance(faces, int) or not low <= faces <= high:
            raise StudySpecError(f"{where}.faces: must be a whole number from {low} to {high}, got {_short(faces)}")
    if "sole_offset" in values:
        offset = values["sole_offset"]
        if not isinstance(offset, list) or len(offset) != 3:
            raise StudySpecError(f"{where}.sole_offset: must be 3 numbers (m, in the contact frame), "
                                 f"got {_short(offset)}")
        values["sole_offset"] = tuple(_number(x, f"{where}.sole_offset") for x in offset)
    try:
        return ContactFriction(**{_FRICTION_FIELD_OF[key]: value for key, value in values.items()})
    except (ValueError, TypeError, ComanipError) as exc:  # (ContactError in newer cores)
        raise StudySpecError(f"{where}: {exc}") from None


def _postures(value) -> Axis:
    if not isinstance(value, Mapping):
        raise StudySpecError(f"postures: must map posture names to joint values, got {_short(value)}")
    if not value:
        raise EmptySweepError("postures: is empty (give at least one named posture)")
    names, settings = [], []
    for name, joints in value.items():
        if not isinstance(name, str) or not name:
            raise StudySpecError(f"postures: posture names must be non-empty strings, got {_short(name)}")
        settings.append(_number_map(joints if joints is not None else {}, f"postures.{name}"))
        names.append(name)
    return Axis("postures", "posture", "postures", tuple(names), None, tuple(settings))


def _axis(item, where: str) -> Axis:
    if not isinstance(item, Mapping):
        raise StudySpecError(f"{where}: must be a mapping (joints:, torque_scale:, mass_scale: or contacts:), "
                             f"got {_short(item)}")
    kinds = [k for k in AXIS_KINDS if k in item]
    if len(kinds) != 1:
        raise StudySpecError(f"{where}: give exactly one of {', '.join(AXIS_KINDS)} "
                             f"(got {', '.join(kinds) or 'none'})")
    kind = kinds[0]
    if kind == "contacts":
        _check_keys(item, ("contacts", "name"), where)
        sets = item["contacts"]
        if not isinstance(sets, Mapping):
            raise StudySpecError(f"{where}.contacts: must map set names to contacts, got {_short(sets)}")
        if not sets:
            raise EmptySweepError(f"{where}.contacts: has no contact set")
        labels = tuple(str(k) for k in sets)
        twice = _repeated(labels)  # (the sets "1" and 1 are both labelled 1)
        if twice is not None:
            raise StudySpecError(f"{where}.contacts: two sets are named '{labels[twice]}' "
                                 f"({', '.join(_short(k) for k in sets if str(k) == labels[twice])}); "
                                 f"give each its own name")
        settings = tuple(_contacts(v if v is not None else [], f"{where}.contacts.{k}") for k, v in sets.items())
        return Axis("contacts", _axis_name(item, "contact_set", where), where, labels, None, settings)
    _check_keys(item, (kind,) + _RANGE_KEYS, where)
    values = _values(item, where, positive=kind in ("torque_scale", "mass_scale"))
    if kind in ("joint", "joints"):
        targets = item[kind]
        if isinstance(targets, str):
            targets = {targets: 1.0}
        elif isinstance(targets, list):
            names = _name_list(targets, f"{where}.{kind}")
            targets = {n: 1.0 for n in names}
        elif isinstance(targets, Mapping):
            targets = _number_map(targets, f"{where}.{kind}")
        else:
            raise StudySpecError(f"{where}.{kind}: must be a joint name, a list of joints or {{joint: coefficient}}, "
                                 f"got {_short(targets)}")
        if not targets:
            raise EmptySweepError(f"{where}.{kind}: names no joint")
        default = next(iter(targets)) if len(targets) == 1 else "joints"
        return Axis("joints", _axis_name(item, default, where), where, values, targets)
    targets = item[kind]
    if kind == "torque_scale":
        if targets == "all":
            targets = None
        else:
            targets = _name_list(targets, f"{where}.torque_scale", "'all' or a list of joints")
            if not targets:
                raise EmptySweepError(f"{where}.torque_scale: names no joint (use 'all' for every actuated joint)")
    else:
        targets = _name_list(targets, f"{where}.mass_scale", "a list of links")
        if not targets:
            raise EmptySweepError(f"{where}.mass_scale: names no link")
    return Axis(kind, _axis_name(item, kind, where), where, values, targets)


def _axis_name(item: Mapping, default: str, where: str) -> str:
    name = item.get("name", default)
    if not isinstance(name, str) or not name.strip() or any(c in name for c in ",\"\n"):
        raise StudySpecError(f"{where}.name: must be a non-empty name without commas or quotes, got {_short(name)}")
    return name.strip()


#: The scales a torque_scale or mass_scale axis may take: beyond them a model is no longer a robot
#: (a torque limit scaled by 1e-300 gives an ellipsoid matrix of 1e-600, which underflows to zero).
SCALE_RANGE = (1e-6, 1e6)


def _values(item: Mapping, where: str, positive: bool) -> tuple:
    """The axis's values: ``values: [...]`` or ``from``, ``to``, ``steps`` (evenly spaced, both ends in).
    ``positive``: scales, in :data:`SCALE_RANGE`."""
    has_list = "values" in item
    has_range = any(k in item for k in ("from", "to", "steps"))
    if has_list == has_range:
        raise StudySpecError(f"{where}: give either values: [...] or from:, to: and steps:")
    if has_list:
        raw = item["values"]
        if not isinstance(raw, list):
            raise StudySpecError(f"{where}.values: must be a list of numbers, got {_short(raw)}")
        if not raw:
            raise EmptySweepError(f"{where}.values: is empty")
        if len(raw) > MAX_CASES:
            raise StudySpecError(f"{where}.values: {len(raw)} values: a study has at most {MAX_CASES} cases")
        values = tuple(_number(x, f"{where}.values[{i}]", positive=positive) for i, x in enumerate(raw))
        if positive:
            for i, x in enumerate(values):
                _check_scale(x, f"{where}.values[{i}]")
        twice = _repeated(values)
        if twice is not None:
            raise StudySpecError(f"{where}.values[{twice}]: {values[twice]:g} is given twice")
        return values
    missing = [k for k in ("from", "to", "steps") if k not in item]
    if missing:
        raise StudySpecError(f"{where}: a range needs from:, to: and steps: ({', '.join(missing)} missing)")
    start = _number(item["from"], f"{where}.from", positive=positive)
    stop = _number(item["to"], f"{where}.to", positive=positive)
    if positive:  # (the values between lie between)
        _check_scale(start, f"{where}.from")
        _check_scale(stop, f"{where}.to")
    steps = item["steps"]
    if isinstance(steps, bool) or not isinstance(steps, int):
        raise StudySpecError(f"{where}.steps: must be a whole number of values, got {_short(steps)}")
    if steps < 1:
        raise EmptySweepError(f"{where}.steps: is {steps}: the sweep has no value")
    if steps > MAX_CASES:  # before any value is made: a typo must not fill the memory
        raise StudySpecError(f"{where}.steps: {steps} values: a study has at most {MAX_CASES} cases")
    if steps == 1 and start != stop:
        raise StudySpecError(f"{where}.steps: 1 value cannot run from {start:g} to {stop:g} "
                             f"(steps >= 2, or values: [...])")
    if steps > 1 and start == stop:
        raise StudySpecError(f"{where}: from and to are both {start:g}: {steps} equal values")
    # The decimals meant, not linspace's round-off: 12 significant digits, and 0 rather than -2.8e-17
    # (not for scales, which are all positive: from 1e-6 to 1e6 would have made its first one 0).
    scale = 0.0 if positive else max(abs(start), abs(stop))
    values = tuple(0.0 if abs(x) <= 1e-12 * scale else float(f"{x:.12g}") for x in np.linspace(start, stop, steps))
    twice = _repeated(values)  # (from 1 to 1.0000000000001: three values of 1 at 12 digits)
    if twice is not None:
        raise StudySpecError(f"{where}.steps: {steps} values from {start!r} to {stop!r} give {values[twice]:.12g} "
                             f"twice at a range's 12 significant digits: fewer steps or a wider range")
    return values


def _repeated(values: tuple) -> Optional[int]:
    """The index of the first value equal to an earlier one, None if all differ (one case each)."""
    seen: set = set()
    for i, x in enumerate(values):
        if x in seen:
            return i
        seen.add(x)
    return None


def _check_scale(x: float, where: str) -> None:
    low, high = SCALE_RANGE
    if not low <= x <= high:
        raise StudySpecError(f"{where}: a scale of {x:g} is outside {low:g} .. {high:g}")


def _contacts(value, where: str) -> tuple:
    """Contacts from ``{frame: kind}`` or a list of frame names (point) and ``{frame: kind}`` entries."""
    if isinstance(value, Mapping):
        items = list(value.items())
    elif isinstance(value, list):
        items = []
        for i, entry in enumerate(value):
            if isinstance(entry, str):
                items.append((entry, "point"))
            elif isinstance(entry, Mapping) and len(entry) == 1:
                items.append(next(iter(entry.items())))
            else:
                raise StudySpecError(f"{where}[{i}]: must be a frame name or {{frame: point|surface}}, "
                                     f"got {_short(entry)}")
    else:
        raise StudySpecError(f"{where}: must be {{frame: point|surface}} or a list of frames, got {_short(value)}")
    contacts, seen = [], set()
    for frame, kind in items:
        if not isinstance(frame, str) or not frame:
            raise StudySpecError(f"{where}: frame names must be non-empty strings, got {_short(frame)}")
        if kind not in CONTACT_KINDS:
            raise StudySpecError(f"{where}.{frame}: kind must be one of {', '.join(CONTACT_KINDS)}, got {_short(kind)}")
        if frame in seen:
            raise StudySpecError(f"{where}: frame '{frame}' is given twice")
        seen.add(frame)
        contacts.append(Contact(frame, kind))
    return tuple(contacts)


# ---------------------------------------------------------------------------------------------- values
def _check_keys(mapping: Mapping, allowed: tuple, where: str) -> None:
    for key in mapping:
        if key not in allowed:
            place = f"{where}: " if where else ""
            raise StudySpecError(f"{place}unknown key {_short(key)} (known: {', '.join(allowed)})")


def _number(value, where: str, positive: bool = False) -> float:
    """A finite real number. A string that spells one as a parameter file's number (``"1e-3"``, which
    a dict read by PyYAML's own YAML 1.1 loader holds as a string) is taken as that number."""
    given = value
    if isinstance(value, str):
        value = yaml_number(value.strip())
        if value is None:
            raise StudySpecError(f"{where}: must be a number, got {_short(given)}")
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
        raise StudySpecError(f"{where}: must be a number, got {_short(given)}")
    try:
        x = float(value)
    except OverflowError:  # an integer beyond the float range (10**400)
        x = math.inf
    if not math.isfinite(x):
        raise StudySpecError(f"{where}: must be finite, got {_short(given)}")
    if positive and x <= 0.0:
        raise StudySpecError(f"{where}: must be > 0, got {_short(given)}")
    return x


def _number_map(value, where: str, positive: bool = False) -> dict:
    if not isinstance(value, Mapping):
        raise StudySpecError(f"{where}: must map names to numbers, got {_short(value)}")
    out = {}
    for key, x in value.items():
        if not isinstance(key, str) or not key:
            raise StudySpecError(f"{where}: names must be non-empty strings, got {_short(key)}")
        out[key] = _number(x, f"{where}.{key}", positive=positive)
    return out


def _name_list(value, where: str, expected: str = "a list of names") -> tuple:
    if isinstance(value, str):
        value = [value]
    if not isinstance(value, list):
        raise StudySpecError(f"{where}: must be {expected}, got {_short(value)}")
    seen: set = set()  # (a set: a list's `in` made 60,000 names take minutes)
    for i, name in enumerate(value):
        if not isinstance(name, str) or not name:
            raise StudySpecError(f"{where}[{i}]: must be a name, got {_short(name)}")
        if name in seen:
            raise StudySpecError(f"{where}[{i}]: '{name}' is given twice")
        seen.add(name)
    return tuple(value)


def _flag(value, where: str) -> bool:
    if isinstance(value, bool):
        return value
    raise StudySpecError(f"{where}: must be true or false, got {_short(value)}")


def _short(value) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


__all__ = ["AXIS_KINDS", "Axis", "EmptySweepError", "FRICTION_FACES", "FrictionSpec", "MAX_AXES", "MAX_CASES",
           "MAX_GRAVITY", "RESERVED_COLUMNS", "RobotSpec", "SCALE_RANGE", "StudyError", "StudyRobotError", "StudySpec",
           "StudySpecError", "StudyWarning", "UnknownNameError", "clip_argument", "load_spec", "located", "parse_spec"]
