"""The cases of a study: the product of its axes, each a full robot state.

Every case starts from the standing configuration (:class:`~comanip_ros.study.robot.StudyRobot`) with
the spec's ``robot.standing`` joint values, then takes the joint values, torque-limit scales, link mass
scales and contact set its axes give. Names are checked here against the model, with the place in
the study file.

- **Joint values** are set in the file's unit (``angles: rad`` or ``deg`` for revolute and continuous
  joints; m for prismatic ones). A value beyond the URDF limits is evaluated as given and reported (a
  :class:`~comanip_ros.study.spec.StudyWarning` per joint, the case's ``out_of_limits``), or clipped to
  the limit with ``clip``.
- **The base** of a floating-base robot keeps the standing orientation and is raised or lowered so that
  the lowest contact frame of the case is at z = 0 (the ellipsoid does not depend on the base position,
  only the reported CoM does).
- **The ground check**: the contact frames' heights above the lowest one, and the normals of surface
  contacts, are compared with those of the standing posture with the same contacts. A frame whose
  height changed by more than ``ground_tolerance`` (m) or a sole whose normal turned by more than
  ``tilt_tolerance`` (rad) is off the ground in that case: reported (``off_ground``, ``lift``, ``tilt``),
  not refused, as a sweep often passes through such states. A fixed-base robot is not checked.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from typing import Mapping, Optional

import numpy as np
import pinocchio as pin

from ..core.model import JointInfo, RobotModel
from .robot import StudyRobot, some_names
from .spec import SCALE_RANGE, Axis, StudySpec, StudySpecError, UnknownNameError

#: Joint values within this (rad or m) of a limit are at the limit, not beyond it.
LIMIT_TOLERANCE = 1e-9


@dataclass(frozen=True, eq=False)
class Case:
    """One state the study evaluates.

    - ``index``: its row in the table (0 ...); ``label``: e.g. ``"knee=1.2, torque_scale=0.5"``.
    - ``parameters``: ``((axis name, value), ...)``, values as in the file (floats, or names).
    - ``joints``: every joint value set (rad or m, clipped when asked), the rest standing.
    - ``torque_scales``: ``{actuated joint: factor}`` of the effort limits; ``mass_scales``: ``{link: factor}``.
    - ``contacts``: the contacts evaluated.
    - ``q``: the configuration (nq), base placed on the ground.
    - ``out_of_limits``: joints whose value was beyond the URDF limits (clipped when ``clip``).
    - ``off_ground``: contact frames lifted or tilted (see the module docstring); ``lift`` (m) the largest
      change of a contact's height above the lowest, ``tilt`` (rad) the largest turn of a sole's normal.
    """

    index: int
    label: str
    parameters: tuple
    joints: Mapping[str, float]
    torque_scales: Mapping[str, float]
    mass_scales: Mapping[str, float]
    contacts: tuple
    q: np.ndarray
    out_of_limits: tuple = ()
    off_ground: tuple = ()
    lift: float = 0.0
    tilt: float = 0.0


@dataclass(frozen=True)
class _Setting:
    """What one value of one axis changes."""

    joints: Mapping[str, float]  # rad or m
    torque_scales: Mapping[str, float]
    mass_scales: Mapping[str, float]
    contacts: Optional[tuple]


def generate_cases(spec: StudySpec, robot: StudyRobot) -> tuple[list[Case], list[str]]:
    """The study's cases, in the order of the axes' product (the first axis outermost), and the warnings
    (one line each: joints beyond their limits).

    :raises UnknownNameError: a joint, link or frame the model lacks (or a joint of the wrong kind).
    :raises StudySpecError: a joint set by two axes. (Messages name the place in the file, not the file:
        :func:`~comanip_ros.study.evaluate.evaluate_study` adds it.)
    """
    model = robot.base
    standing_joints = _joint_values(model, spec.robot.standing, spec, "robot.standing")
    _check_contacts(model, robot.contacts, "robot.contacts")
    axes = [_settings(axis, spec, robot) for axis in spec.axes]
    _check_overlaps(spec.axes, axes)
    if spec.friction is not None:
        frames = {c.frame for c in robot.contacts}
        frames |= {c.frame for settings in axes for s in settings if s.contacts for c in s.contacts}
        for frame in spec.friction.frames:
            if frame not in frames:
                raise UnknownNameError(f"friction.frames: '{frame}' is not a contact of the study "
                                       f"(contacts: {', '.join(sorted(frames)) or 'none'})")

    limits = _Limits(model, spec)
    reference = robot.standing.copy()
    for name, value in standing_joints.items():
        _set_joint(reference, model.joint(name), limits.apply(name, value, None)[0])
    ground = _Ground(model, reference, spec.ground_tolerance, spec.tilt_tolerance)

    texts = [axis.value_labels() for axis in spec.axes]
    cases = []
    for index, combination in enumerate(itertools.product(*(range(len(a.values)) for a in spec.axes))):
        joints = dict(standing_joints)
        torque_scales: dict[str, float] = {}
        mass_scales: dict[str, float] = {}
        contacts = robot.contacts
        parameters, labels = [], []
        for axis, settings, text, i in zip(spec.axes, axes, texts, combination):
            setting, value = settings[i], axis.values[i]
            joints.update(setting.joints)
            for joint, factor in setting.torque_scales.items():
                torque_scales[joint] = torque_scales.get(joint, 1.0) * factor
            for link, factor in setting.mass_scales.items():
                mass_scales[link] = mass_scales.get(link, 1.0) * factor
            if setting.contacts is not None:
                contacts = setting.contacts
            parameters.append((axis.name, value))
            labels.append(f"{axis.name}={text[i]}" if axis.numeric else text[i])
        _check_products(spec.axes, torque_scales, "torque_scale", "joint", labels)
        _check_products(spec.axes, mass_scales, "mass_scale", "link", labels)
        q = robot.standing.copy()
        evaluated, beyond = {}, []
        for name, value in joints.items():
            evaluated[name], outside = limits.apply(name, value, index)
            if outside:
                beyond.append(name)
            _set_joint(q, model.joint(name), evaluated[name])
        off, lift, tilt = ground.place(q, contacts)
        cases.append(Case(index=index, label=", ".join(labels), parameters=tuple(parameters), joints=evaluated,
                          torque_scales={k: v for k, v in torque_scales.items() if v != 1.0},
                          mass_scales={k: v for k, v in mass_scales.items() if v != 1.0}, contacts=tuple(contacts),
                          q=q, out_of_limits=tuple(beyond), off_ground=off, lift=lift, tilt=tilt))
    return cases, limits.warnings(cases)


# ---------------------------------------------------------------------------------------------- axes
def _settings(axis: Axis, spec: StudySpec, robot: StudyRobot) -> list[_Setting]:
    """What each value of ``axis`` changes, names checked."""
    model = robot.base
    none: dict = {}
    if axis.kind == "postures":
        return [_Setting(_joint_values(model, joints, spec, f"postures.{name}"), none, none, None)
                for name, joints in zip(axis.values, axis.settings)]
    if axis.kind == "contacts":
        for name, contacts in zip(axis.values, axis.settings):
            _check_contacts(model, contacts, f"{axis.where}.contacts.{name}")
        return [_Setting(none, none, none, contacts) for contacts in axis.settings]
    if axis.kind == "joints":
        out = []
        for value in axis.values:
            raw = {name: coefficient * value for name, coefficient in axis.targets.items()}
            out.append(_Setting(_joint_values(model, raw, spec, f"{axis.where}.joints"), none, none, None))
        return out
    if axis.kind == "torque_scale":
        joints = robot.check_torque_joints(axis.targets, f"{axis.where}.torque_scale")
        return [_Setting(none, {j: value for j in joints}, none, None) for value in axis.values]
    robot.check_links(axis.targets, f"{axis.where}.mass_scale")
    return [_Setting(none, none, {link: value for link in axis.targets}, None) for value in axis.values]


def _check_products(axes: tuple, scales: Mapping[str, float], kind: str, what: str, labels: list) -> None:
    """Two axes of one kind multiply their scales: the product must lie in SCALE_RANGE too (1e-6 x 1e-6
    is past the bound each axis keeps)."""
    low, high = SCALE_RANGE
    for name, scale in scales.items():
        if not low <= scale <= high:
            wheres = " and ".join(a.where for a in axes if a.kind == kind)
            raise StudySpecError(f"{wheres}: in case '{', '.join(labels)}' the scales of {what} '{name}' multiply "
                                 f"to {scale:g}, outside {low:g} .. {high:g}")


def _check_overlaps(axes: tuple, settings: list) -> None:
    """A joint may be set by one axis only (the standing values are the base every axis changes)."""
    owner: dict[str, str] = {}
    for axis, values in zip(axes, settings):
        names = {name for s in values for name in s.joints}
        for name in sorted(names):
            if name in owner:
                raise StudySpecError(f"{axis.where}: joint '{name}' is set by {owner[name]} too; "
                                     f"an axis's joints must be its own")
            owner[name] = axis.where


#: rad or m: a joint value beyond this is a mistake (the node and the bag tools refuse it too).
MAX_JOINT_VALUE = 1e9


def _joint_values(model: RobotModel, values: Mapping[str, float], spec: StudySpec, where: str) -> dict[str, float]:
    """``{joint: value}`` in the file's unit to rad (revolute, continuous) or m (prismatic), joints checked."""
    out = {}
    for name, value in values.items():
        joint = _joint(model, name, where)
        out[name] = value if is_prismatic(joint) else value * spec.angle_factor
        if not abs(out[name]) <= MAX_JOINT_VALUE:  # (NaN fails too) a coefficient times a value
            raise StudySpecError(f"{where}: joint '{name}' would be set to {out[name]:g} (rad or m): beyond "
                                 f"{MAX_JOINT_VALUE:g}, no joint value")
    return out


def _joint(model: RobotModel, name: str, where: str) -> JointInfo:
    if name not in model.joint_names:
        movable = list(model.joint_names)
        raise UnknownNameError(f"{where}: unknown joint '{name}'; movable joints are: {some_names(movable)}")
    joint = model.joint(name)
    if not joint.single_dof:
        raise UnknownNameError(f"{where}: joint '{name}' has {joint.nv} degrees of freedom; a study sets "
                               f"single-DoF joints (revolute, continuous, prismatic)")
    return joint


def _check_contacts(model: RobotModel, contacts: tuple, where: str) -> None:
    for contact in contacts:
        if not model.has_frame(contact.frame):
            raise UnknownNameError(f"{where}: unknown frame '{contact.frame}' (not a link, joint or frame of "
                                   f"the model)")


def is_prismatic(joint: JointInfo) -> bool:
    """Whether ``joint`` moves along an axis (its values in m), not about one (rad, or the study's angle unit)."""
    return "Prismatic" in joint.type or joint.type in ("JointModelPX", "JointModelPY", "JointModelPZ")


def _set_joint(q: np.ndarray, joint: JointInfo, value: float) -> None:
    if joint.continuous:  # (cos, sin) of the angle
        q[joint.idx_q:joint.idx_q + 2] = (math.cos(value), math.sin(value))
    else:
        q[joint.idx_q] = value


# ---------------------------------------------------------------------------------------------- limits
class _Limits:
    """The URDF position limits: values beyond them are recorded (per joint, the cases and the extreme
    values) and clipped when the study asks."""

    def __init__(self, model: RobotModel, spec: StudySpec):
        self.model, self.spec = model, spec
        self._beyond: dict[str, list] = {}

    def bounds(self, name: str) -> Optional[tuple[float, float]]:
        joint = self.model.joint(name)
        if joint.continuous:
            return None
        lo = float(self.model.model.lowerPositionLimit[joint.idx_q])
        hi = float(self.model.model.upperPositionLimit[joint.idx_q])
        if not (math.isfinite(lo) and math.isfinite(hi)) or lo > hi:
            return None  # no usable limits in the URDF
        return lo, hi

    def apply(self, name: str, value: float, case: Optional[int]) -> tuple[float, bool]:
        """``(value to evaluate, whether value is beyond the limits)``: the value clipped when the study
        clips. Values beyond the limits are recorded for :meth:`warnings` (with ``case``, when given)."""
        bounds = self.bounds(name)
        if bounds is None or bounds[0] - LIMIT_TOLERANCE <= value <= bounds[1] + LIMIT_TOLERANCE:
            return value, False
        if case is not None:
            self._beyond.setdefault(name, []).append((case, value))
        if self.spec.clip:
            return min(max(value, bounds[0]), bounds[1]), True
        return value, True

    def warnings(self, cases: list) -> list[str]:
        lines = []
        for name, hits in self._beyond.items():
            joint = self.model.joint(name)
            bounds = self.bounds(name)
            if bounds is None:  # (only a joint with limits has values beyond them)
                continue
            lo, hi = bounds
            factor = 1.0 if is_prismatic(joint) else self.spec.angle_factor
            unit = "m" if is_prismatic(joint) else self.spec.angles
            values = [v / factor for _, v in hits]
            first, last = cases[hits[0][0]].label, cases[hits[-1][0]].label
            where = f"case '{first}'" if len(hits) == 1 else f"{len(hits)} cases, '{first}' to '{last}'"
            action = ("clipped to the limit" if self.spec.clip
                      else "evaluated as given (clip: true or --clip clips them)")
            lines.append(f"joint '{name}': values {min(values):.4g} .. {max(values):.4g} {unit} beyond its limits "
                         f"[{lo / factor:.4g}, {hi / factor:.4g}] in {where}; {action}")
        return lines


# ---------------------------------------------------------------------------------------------- ground
class _Ground:
    """Places a floating base on its contacts and compares the contacts with the standing posture."""

    def __init__(self, robot: RobotModel, reference: np.ndarray, tolerance: float, tilt_tolerance: float):
        self.robot, self.model = robot, robot.model
        self.data = self.model.createData()
        self.reference = reference
        self.tolerance, self.tilt_tolerance = tolerance, tilt_tolerance
        self._standing: dict[tuple, tuple] = {}

    def _frames(self, q: np.ndarray, contacts: tuple) -> tuple[np.ndarray, np.ndarray]:
        """Heights (m, world z) and unit normals (the frames' z axes) of the contact frames at ``q``."""
        pin.framesForwardKinematics(self.model, self.data, q)
        placements = [self.data.oMf[self.robot.frame_id(c.frame)] for c in contacts]
        heights = np.array([p.translation[2] for p in placements])
        normals = np.array([p.rotation[:, 2] for p in placements])
        return heights, normals

    def place(self, q: np.ndarray, contacts: tuple) -> tuple[tuple, float, float]:
        """Lower or raise the base in ``q`` (in place) so that the lowest contact is at z = 0; the frames
        off the ground, the largest height change (m) and the largest sole turn (rad)."""
        if not self.robot.floating_base or not contacts:
            return (), 0.0, 0.0
        heights, normals = self._frames(q, contacts)
        lowest = float(heights.min())
        q[2] -= lowest
        key = tuple(contacts)
        if key not in self._standing:
            h0, n0 = self._frames(self.reference, contacts)
            self._standing[key] = (h0 - h0.min(), n0)
        h0, n0 = self._standing[key]
        change = np.abs(heights - lowest - h0)
        # The angle between the normals from atan2 (arccos loses half the digits near 0).
        turn = np.arctan2(np.linalg.norm(np.cross(normals, n0), axis=1), np.einsum("ij,ij->i", normals, n0))
        surface = np.array([c.kind == "surface" for c in contacts])
        turn = np.where(surface, turn, 0.0)
        off = tuple(c.frame for c, dh, dn in zip(contacts, change, turn)
                    if dh > self.tolerance or dn > self.tilt_tolerance)
        return off, float(change.max()), float(turn.max())


__all__ = ["Case", "LIMIT_TOLERANCE", "generate_cases"]
