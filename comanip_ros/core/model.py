"""Robot model: a Pinocchio model plus what the manipulability needs to know about its joints.

A :class:`RobotModel` knows, for every movable joint, where it sits in ``q`` (size nq) and ``v``
(size nv), which velocity DoF are actuated (the selection ``B`` of the specification: every DoF
except the free-flyer and joints declared passive) and the effort limit of each actuated DoF
(N m for revolute joints, N for prismatic ones).
"""

from __future__ import annotations

import logging
import math
import warnings
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable, Mapping, Sequence, Union

import numpy as np
import pinocchio as pin

from ..exceptions import (
    ConfigurationError,
    ModelError,
    PlaceholderLimitWarning,
    TorqueLimitError,
    UnknownFrameError,
    UnknownJointError,
)

LOG = logging.getLogger(__name__)

#: Effort limits at or above this (N m or N) are taken for URDF placeholders (Solo12 says 1000).
PLACEHOLDER_EFFORT = 1000.0

UrdfSource = Union[str, Path]


@dataclass(frozen=True)
class JointInfo:
    """One movable joint of the model and its place in ``q`` and ``v``.

    ``continuous`` joints (URDF ``continuous``) take two configuration values in Pinocchio,
    ``(cos(angle), sin(angle))``, for one velocity DoF.
    """

    name: str
    joint_id: int
    type: str
    idx_q: int
    nq: int
    idx_v: int
    nv: int
    actuated: bool

    @property
    def q_slice(self) -> slice:
        return slice(self.idx_q, self.idx_q + self.nq)

    @property
    def v_slice(self) -> slice:
        return slice(self.idx_v, self.idx_v + self.nv)

    @property
    def continuous(self) -> bool:
        return self.nq == 2 and self.nv == 1

    @property
    def single_dof(self) -> bool:
        """True for joints a ``sensor_msgs/JointState`` entry describes (revolute, prismatic, continuous)."""
        return self.nv == 1


def _read_urdf(source: UrdfSource) -> str:
    if isinstance(source, Path):
        path = source
    elif isinstance(source, str) and source.lstrip().startswith("<"):
        return source
    elif isinstance(source, str):
        path = Path(source)
    else:
        raise ModelError(f"URDF source must be a path or an XML string, not {type(source).__name__}")
    try:
        return path.read_text()
    except OSError as exc:
        raise ModelError(f"cannot read URDF file '{path}': {exc.strerror or exc}") from exc


def _parse_urdf(xml: str) -> tuple[str, dict[str, float | None], str]:
    """Robot name, ``{joint: effort or None}`` and root link, read from the URDF text itself.

    Read here rather than from ``model.effortLimit`` because Pinocchio versions differ in what they
    store for a joint without ``<limit>`` (0, inf or DBL_MAX), and we must tell "missing" apart.
    """
    try:
        root = ET.fromstring(xml)
    except ET.ParseError as exc:
        raise ModelError(f"URDF is not well-formed XML: {exc}") from exc
    if root.tag != "robot":
        raise ModelError(f"URDF root element must be <robot>, found <{root.tag}>")
    efforts: dict[str, float | None] = {}
    # Only the robot's own joints: <transmission> blocks also hold <joint name=...> elements.
    for joint in root.findall("joint"):
        name = joint.get("name")
        if name is None:
            continue
        limit = joint.find("limit")
        effort = None if limit is None else limit.get("effort")
        try:
            efforts[name] = None if effort is None else float(effort)
        except ValueError:
            efforts[name] = math.nan
    children = {c.get("link") for j in root.findall("joint") for c in j.findall("child")}
    roots = [link.get("name") for link in root.findall("link") if link.get("name") not in children]
    return root.get("name", ""), efforts, (roots[0] if roots else "")


def _require_finite(x: np.ndarray, name: str) -> None:
    """One dot product is the cheap finiteness test; the element-wise one only names the culprit
    (and lets huge but finite values, whose square overflows, pass)."""
    if not math.isfinite(x @ x):
        bad = np.flatnonzero(~np.isfinite(x)).tolist()
        if bad:
            raise ConfigurationError(f"{name} has non-finite entries at indices {bad}")


class RobotModel:
    """A Pinocchio model with joint bookkeeping, actuation selection and effort limits.

    Build it with :meth:`from_urdf`. Attributes:

    - ``model``: the ``pinocchio.Model`` (gravity ``model.gravity``, default -9.81 m/s^2 along z).
    - ``floating_base``: whether the first joint is a free-flyer (6 unactuated DoF first in ``v``).
    - ``joints``: the movable joints (free-flyer excluded), in Pinocchio order.
    - ``actuated_dofs``: indices in ``v`` of the actuated DoF, the columns ``B`` selects (size k).
    - ``effort_limits``: effort limit of each actuated DoF (size k), NaN where none is known.
    """

    def __init__(
        self,
        model: pin.Model,
        *,
        floating_base: bool,
        passive_joints: Iterable[str] = (),
        urdf_efforts: Mapping[str, float | None] | None = None,
        effort_limits: Mapping[str, float] | None = None,
        name: str = "",
        root_link: str = "",
    ):
        self.model = model
        #: The URDF's root link (the base link of a legged robot): the default output frame.
        self.root_link = root_link or (model.frames[1].name if len(model.frames) > 1 else "world")
        self.floating_base = floating_base
        self.name = name or model.name
        passive = tuple(passive_joints)
        first = 2 if floating_base else 1
        movable = [model.names[i] for i in range(first, model.njoints)]
        for joint_name in passive:
            if joint_name not in movable:
                raise UnknownJointError(joint_name, movable)
        joints = []
        for jid in range(first, model.njoints):
            jm = model.joints[jid]
            joints.append(
                JointInfo(
                    name=model.names[jid],
                    joint_id=jid,
                    type=jm.shortname(),
                    idx_q=jm.idx_q,
                    nq=jm.nq,
                    idx_v=jm.idx_v,
                    nv=jm.nv,
                    actuated=model.names[jid] not in passive,
                )
            )
        self.joints: tuple[JointInfo, ...] = tuple(joints)
        self.passive_joints = passive
        self._by_name = {j.name: j for j in self.joints}
        self.actuated_dofs = np.array(
            [j.idx_v + i for j in self.joints if j.actuated for i in range(j.nv)], dtype=int
        )
        self.actuated_names: tuple[str, ...] = tuple(
            j.name if j.nv == 1 else f"{j.name}[{i}]" for j in self.joints if j.actuated for i in range(j.nv)
        )
        self._urdf_efforts = dict(urdf_efforts or {})
        self.effort_limits = np.full(len(self.actuated_dofs), np.nan)
        self.set_effort_limits(effort_limits or {})
        # Joints whose configuration lives on a manifold (free-flyer quaternion, continuous
        # joints' (cos, sin)) must be normalised before Pinocchio uses q.
        self.needs_normalization = model.nq != model.nv
        self._q_shape, self._v_shape = (model.nq,), (model.nv,)

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_urdf(
        cls,
        urdf: UrdfSource,
        floating_base: bool = True,
        passive_joints: Sequence[str] = (),
        effort_limits: Mapping[str, float] | None = None,
        gravity: Sequence[float] | None = None,
    ) -> "RobotModel":
        """Load a model from a URDF file path or XML string.

        :param urdf: path (``str`` or ``Path``) or the URDF XML itself (a string starting with ``<``).
        :param floating_base: add a free-flyer root joint (legged robots) or keep the root fixed.
        :param passive_joints: names of joints that have no actuator (excluded from ``B``).
        :param effort_limits: ``{joint: limit}`` overrides of the URDF effort limits (N m or N).
        :param gravity: world gravity vector in m/s^2; default ``(0, 0, -9.81)``.
        """
        xml = _read_urdf(urdf)
        robot_name, urdf_efforts, root_link = _parse_urdf(xml)
        try:
            if floating_base:
                model = pin.buildModelFromXML(xml, pin.JointModelFreeFlyer())
            else:
                model = pin.buildModelFromXML(xml)
        except (RuntimeError, ValueError) as exc:
            raise ModelError(f"Pinocchio cannot build a model from this URDF: {exc}") from exc
        if gravity is not None:
            g = np.asarray(gravity, dtype=float)
            if g.shape != (3,) or not np.all(np.isfinite(g)):
                raise ModelError(f"gravity must be 3 finite numbers, got {gravity!r}")
            model.gravity.linear = g
        return cls(
            model,
            floating_base=floating_base,
            passive_joints=passive_joints,
            urdf_efforts=urdf_efforts,
            effort_limits=effort_limits,
            name=robot_name,
            root_link=root_link,
        )

    # ------------------------------------------------------------------ sizes and names
    @property
    def nq(self) -> int:
        return self.model.nq

    @property
    def nv(self) -> int:
        return self.model.nv

    @property
    def num_actuated(self) -> int:
        """k, the number of actuated DoF (columns of ``Jtau``)."""
        return len(self.actuated_dofs)

    @property
    def joint_names(self) -> tuple[str, ...]:
        return tuple(j.name for j in self.joints)

    def joint(self, name: str) -> JointInfo:
        try:
            return self._by_name[name]
        except KeyError:
            raise UnknownJointError(name, list(self._by_name)) from None

    def has_frame(self, name: str) -> bool:
        return self.model.existFrame(name)

    def frame_id(self, name: str) -> int:
        if not self.model.existFrame(name):
            raise UnknownFrameError(name)
        return self.model.getFrameId(name)

    # ------------------------------------------------------------------ effort limits
    def set_effort_limits(self, overrides: Mapping[str, float]) -> None:
        """Recompute ``effort_limits`` from the URDF values and ``{joint: limit}`` overrides."""
        for joint_name in overrides:
            joint = self.joint(joint_name)
            if not joint.actuated:
                raise ModelError(f"effort limit given for passive joint '{joint_name}'")
        limits = []
        for j in self.joints:
            if not j.actuated:
                continue
            value = overrides.get(j.name, self._urdf_efforts.get(j.name))
            limits.extend([math.nan if value is None else float(value)] * j.nv)
        self.effort_limits = np.array(limits, dtype=float)
        self.effort_overrides = dict(overrides)

    def torque_limits(self) -> np.ndarray:
        """Effort limit of every actuated DoF (size k), checked.

        :raises TorqueLimitError: naming every joint whose limit is missing, zero, negative or not finite.
        Warns (:class:`PlaceholderLimitWarning`) when limits look like URDF placeholders.
        """
        limits = self.effort_limits
        bad = [
            (name, None if math.isnan(value) and self._urdf_efforts.get(name.split("[")[0]) is None else value)
            for name, value in zip(self.actuated_names, limits.tolist())
            if not (math.isfinite(value) and value > 0.0)
        ]
        if bad:
            raise TorqueLimitError(bad)
        placeholders = [n for n, value in zip(self.actuated_names, limits.tolist())
                        if value >= PLACEHOLDER_EFFORT and n.split("[")[0] not in self.effort_overrides]
        if placeholders:
            message = (
                f"{len(placeholders)} of {len(limits)} effort limits are >= {PLACEHOLDER_EFFORT:g} "
                f"({', '.join(placeholders[:4])}{' ...' if len(placeholders) > 4 else ''}): they look like URDF "
                f"placeholders, not actuator limits; give real ones as effort_limits overrides"
            )
            LOG.warning(message)
            warnings.warn(message, PlaceholderLimitWarning, stacklevel=3)
        return limits.copy()

    # ------------------------------------------------------------------ configurations
    def neutral(self) -> np.ndarray:
        """Pinocchio's neutral configuration (base at the origin, level; joints at zero)."""
        return pin.neutral(self.model)

    def random_configuration(self, rng: np.random.Generator, joint_range: float = math.pi) -> np.ndarray:
        """A random ``q``: joints uniform within their URDF limits (clipped to +-joint_range),
        a random base position in the unit cube and a uniformly random base orientation."""
        q = self.neutral()
        lo = np.maximum(self.model.lowerPositionLimit, -joint_range)
        hi = np.minimum(self.model.upperPositionLimit, joint_range)
        for j in self.joints:
            if j.continuous:
                angle = rng.uniform(-math.pi, math.pi)
                q[j.idx_q:j.idx_q + 2] = (math.cos(angle), math.sin(angle))
            elif j.nq == j.nv:
                s = j.q_slice
                q[s] = rng.uniform(lo[s], hi[s])
        if self.floating_base:
            q[:3] = rng.uniform(-1.0, 1.0, 3)
            quat = rng.normal(size=4)
            q[3:7] = quat / np.linalg.norm(quat)
        return q

    def check_configuration(self, q, v=None) -> tuple[np.ndarray, np.ndarray]:
        """Validate sizes and finiteness; return ``(q, v)`` as float arrays (``v`` zero if None).

        Unit quaternions and continuous joints' (cos, sin) pairs are renormalised (a copy).
        :raises ConfigurationError: wrong length, NaN or inf, or a zero quaternion.
        """
        q = np.array(q, dtype=float)  # a copy: the result keeps the q it was computed at
        if q.shape != self._q_shape:
            raise ConfigurationError(f"q must have shape ({self.nq},), got {q.shape}")
        _require_finite(q, "q")
        if self.needs_normalization and not pin.isNormalized(self.model, q, 1e-10):
            q = pin.normalize(self.model, q)
            if not pin.isNormalized(self.model, q, 1e-6):
                raise ConfigurationError("q has a zero quaternion or (cos, sin) pair that cannot be normalised")
        if v is None:
            return q, np.zeros(self.nv)
        v = np.asarray(v, dtype=float)
        if v.shape != self._v_shape:
            raise ConfigurationError(f"v must have shape ({self.nv},), got {v.shape}")
        _require_finite(v, "v")
        return q, v

    def __repr__(self) -> str:
        base = "floating" if self.floating_base else "fixed"
        return f"RobotModel('{self.name}', {base} base, nq={self.nq}, nv={self.nv}, actuated={self.num_actuated})"
