"""The study's robot: its model, standing configuration, and design variants of it.

A variant changes what the cases sweep outside the configuration: effort limits scaled (a torque-limit
scale) and links made heavier or lighter (a link mass scale). Each variant is a fresh
:class:`~comanip_ros.core.model.RobotModel` loaded from the same URDF text, so that no variant ever
changes the model another one (or an analyzer built on it) uses.

**Link mass scale.** Pinocchio merges every link into the body of the joint that moves it (a link
fixed to its parent joins the parent's body): ``model.inertias[j]`` is the sum of the links' inertias,
each expressed in the joint frame. The links' own inertias are no longer in the model (Pinocchio
3.7 and 4 leave ``Frame.inertia`` empty), so they are read from the URDF's ``<inertial>`` elements
and placed with the link's BODY frame (``frame.placement``, relative to its joint). Scaling link ``L``
by ``s`` scales its mass, first moment and rotational inertia (its CoM stays): the joint's inertia,
linear in its dynamic parameters ``pi = (m, m c, I)``, becomes ``pi_j + (s - 1) pi_L``. This is the
model Pinocchio builds from the URDF with that link's ``<mass>`` and ``<inertia>`` multiplied by ``s``.
"""

from __future__ import annotations

import contextlib
import xml.etree.ElementTree as ET
from typing import Mapping, Optional

import numpy as np
import pinocchio as pin

from ..core.contacts import Contact
from ..core.model import RobotModel, read_urdf_text
from ..core.planar import planar_chain, planar_chain_urdf
from ..core.robots import RobotPreset, preset
from ..exceptions import ModelError, UnknownJointError
from .spec import RobotSpec, StudyRobotError, UnknownNameError


class StudyRobot:
    """The robot of a study (from a :class:`~comanip_ros.study.spec.RobotSpec`).

    - ``base``: the model as specified (no scale), a :class:`RobotModel`.
    - ``xml``: its URDF text (links' inertias for the mass scales).
    - ``contacts``: the study's default contacts (the spec's, else the preset's, else none).
    - ``standing``: the standing configuration (nq): the preset's (its SRDF state, base lowered onto its
      contacts), or neutral for a URDF or a planar chain; the spec's ``standing`` joint values are
      applied later, with the other joint values (:mod:`.cases`).
    - :meth:`variant`: the model with torque-limit and link mass scales.

    :raises StudyRobotError: (a ModelError) a URDF that cannot be loaded, an unknown preset, an effort
        limit the model refuses, naming the key (``robot.urdf``, ``robot.effort_limits.joint2``).
    :raises UnknownNameError: an unknown passive joint or effort-limit joint, naming the key.
    """

    def __init__(self, spec: RobotSpec):
        self.spec = spec
        self._preset: Optional[RobotPreset] = None
        with _at(self.place):
            if spec.preset is not None:
                self._preset = preset(spec.preset)  # ModelError naming the known presets
                self.xml = read_urdf_text(self._preset.urdf_path())
                self.efforts = {**self._preset.effort_limits, **spec.effort_limits}
            elif spec.planar is not None:
                self.xml = planar_chain_urdf(spec.planar)
                self.efforts = dict(spec.effort_limits)
            elif spec.urdf is not None:
                self.xml = read_urdf_text(spec.urdf)  # ModelError naming the file
                self.efforts = dict(spec.effort_limits)
            else:
                raise ModelError("one of preset, urdf and planar must be set")
        self.base = self._load()
        if spec.contacts is not None:
            self.contacts: tuple[Contact, ...] = tuple(spec.contacts)
        else:
            self.contacts = tuple(self._preset.contacts) if self._preset is not None else ()
        if self._preset is not None:
            self.standing = self._preset.standing_configuration(self.base)
        else:
            self.standing = self.base.neutral()
        # Each actuated joint's effort limit as specified (N m or N): what the torque scales multiply.
        limits = iter(self.base.effort_limits.tolist())
        self.joint_limits: dict[str, float] = {}
        for joint in self.base.joints:
            if joint.actuated:
                values = [next(limits) for _ in range(joint.nv)]
                self.joint_limits[joint.name] = values[0]
        self._inertias: Optional[dict] = None

    @property
    def name(self) -> str:
        return self.spec.description

    @property
    def place(self) -> str:
        """Where the study file says which robot: the place of an error loading it."""
        return "robot.urdf" if self.spec.urdf is not None else "robot.planar" if self.spec.planar else "robot"

    def _load(self) -> RobotModel:
        """A fresh model as specified: every variant is one of these, changed."""
        robot = self._bare()
        if self.efforts:
            try:
                robot.set_effort_limits(self.efforts)
            except UnknownJointError as exc:
                raise UnknownNameError(f"robot.effort_limits: {exc}") from None
            except ModelError as exc:  # a passive joint's limit, a limit out of the model's range
                raise StudyRobotError(f"{self.effort_place(exc)}: {exc}") from None
        return robot

    def _bare(self) -> RobotModel:
        """The model as specified but for the effort-limit overrides."""
        spec = self.spec
        try:
            with _at(self.place):
                if self._preset is not None:
                    robot = RobotModel.from_urdf(self.xml, floating_base=self._preset.floating_base)
                elif spec.planar is not None:
                    robot = planar_chain(spec.planar, gravity=spec.gravity or (0.0, 0.0, 0.0))
                else:
                    floating = True if spec.floating_base is None else spec.floating_base  # (the spec's default)
                    robot = RobotModel.from_urdf(self.xml, floating_base=floating,
                                                 passive_joints=spec.passive_joints, gravity=spec.gravity)
        except UnknownJointError as exc:  # only the passive joints name joints here
            raise UnknownNameError(f"robot.passive_joints: {exc}") from None
        return robot

    def effort_place(self, error: ModelError) -> str:
        """The key of ``robot.effort_limits`` the model refuses (``robot.effort_limits.joint2``): the one
        it refuses alone, or the one whose joint a :class:`TorqueLimitError` names; else the mapping."""
        named = {name.split("[")[0] for name in getattr(error, "joints", ())}
        robot = self._bare() if not named else None
        for name, value in self.spec.effort_limits.items():
            if name in named:
                return f"robot.effort_limits.{name}"
            if robot is not None:
                try:
                    robot.set_effort_limits({name: value})
                except ModelError:
                    return f"robot.effort_limits.{name}"
        return "robot.effort_limits"

    # ------------------------------------------------------------------ variants
    def variant(self, torque_scales: Mapping[str, float], mass_scales: Mapping[str, float]) -> RobotModel:
        """The model with the effort limits of the joints in ``torque_scales`` multiplied by their
        scales and the links in ``mass_scales`` scaled (module docstring): a fresh model (the caller
        keeps the ones it reuses); no scale at all: :attr:`base`. Names must have been checked
        (:meth:`check_torque_joints`, :meth:`check_links`)."""
        if not torque_scales and not mass_scales:
            return self.base
        robot = self._load()
        if mass_scales:
            scale_link_inertias(robot, mass_scales, self.link_inertias())
        if torque_scales:
            overrides = dict(self.efforts)
            for joint, scale in torque_scales.items():
                overrides[joint] = self.joint_limits[joint] * scale
            robot.set_effort_limits(overrides)
        return robot

    def check_torque_joints(self, joints, where: str) -> tuple[str, ...]:
        """The actuated joints a torque scale applies to (None: all). :raises UnknownNameError:."""
        if joints is None:
            return tuple(self.joint_limits)
        for name in joints:
            if name not in self.joint_limits:
                if name in self.base.joint_names:
                    raise UnknownNameError(f"{where}: joint '{name}' is passive: it has no torque to scale")
                raise UnknownNameError(f"{where}: unknown joint '{name}'; actuated joints are: "
                                       f"{some_names(list(self.joint_limits))}")
        return tuple(joints)

    def check_links(self, links, where: str) -> None:
        """Every link can be mass-scaled: a link of the model with a mass in the URDF."""
        inertias = self.link_inertias()
        model = self.base.model
        for link in links:
            if not model.existFrame(link, pin.FrameType.BODY):
                bodies = [f.name for f in model.frames if f.type == pin.FrameType.BODY]
                raise UnknownNameError(f"{where}: unknown link '{link}'; links are: {some_names(bodies)}")
            if link not in inertias or inertias[link].mass <= 0.0:
                raise UnknownNameError(f"{where}: link '{link}' has no mass in the URDF (no <inertial>): "
                                       f"nothing to scale")

    def link_inertias(self) -> dict:
        """Each link's own inertia from the URDF (:func:`urdf_link_inertias`), read once."""
        if self._inertias is None:
            self._inertias = urdf_link_inertias(self.xml)
        return self._inertias


def urdf_link_inertias(xml: str) -> dict[str, pin.Inertia]:
    """``{link: inertia}`` of the URDF's links that have an ``<inertial>``, each in its link's frame:
    mass (kg), CoM at the inertial origin (m), rotational inertia about the CoM (kg m^2) turned by the
    origin's roll-pitch-yaw, as Pinocchio's URDF parser makes them."""
    root = ET.fromstring(xml)
    out = {}
    for link in root.findall("link"):
        inertial = link.find("inertial")
        name = link.get("name")
        if inertial is None or name is None:
            continue
        origin = inertial.find("origin")
        xyz = _floats(origin.get("xyz", "0 0 0") if origin is not None else "0 0 0")
        rpy = _floats(origin.get("rpy", "0 0 0") if origin is not None else "0 0 0")
        mass_element = inertial.find("mass")
        mass = float(mass_element.get("value", 0.0)) if mass_element is not None else 0.0
        element = inertial.find("inertia")

        def get(key: str, element=element) -> float:  # (this link's element)
            return float(element.get(key, 0.0)) if element is not None else 0.0

        inertia = np.array([[get("ixx"), get("ixy"), get("ixz")],
                            [get("ixy"), get("iyy"), get("iyz")],
                            [get("ixz"), get("iyz"), get("izz")]])
        R = pin.rpy.rpyToMatrix(*rpy)
        out[name] = pin.Inertia(mass, xyz, R @ inertia @ R.T)
    return out


def scale_link_inertias(robot: RobotModel, scales: Mapping[str, float], inertias: Mapping[str, pin.Inertia]) -> None:
    """Scale in place, in ``robot.model``, the mass and inertia of each link of ``scales`` by its factor
    (dimensionless, > 0); ``inertias``: the links' own (:func:`urdf_link_inertias`). See the module
    docstring. Do it before any analyzer uses the model (an analyzer keeps nothing of the inertias,
    but one evaluating meanwhile would see a half-changed model)."""
    model = robot.model
    for link, scale in scales.items():
        frame = model.frames[model.getFrameId(link, pin.FrameType.BODY)]
        joint = frame.parentJoint
        own = frame.placement.act(inertias[link]).toDynamicParameters()
        params = model.inertias[joint].toDynamicParameters() + (float(scale) - 1.0) * own
        model.inertias[joint] = pin.Inertia.FromDynamicParameters(params)


@contextlib.contextmanager
def _at(place: str):
    """A model error raised within, with the study file's ``place`` first (one line naming it)."""
    try:
        yield
    except UnknownJointError:
        raise  # (the caller knows which key names the joint)
    except ModelError as exc:
        raise StudyRobotError(f"{place}: {exc}") from None


def _floats(text: str) -> np.ndarray:
    values = np.array([float(x) for x in text.split()], dtype=float)
    if values.shape != (3,):
        raise ModelError(f"URDF <inertial> origin needs 3 values, got {text!r}")
    return values


def some_names(names: list, n: int = 10) -> str:
    """The first ``n`` of ``names`` for an error message, joined, `` ...`` where there are more."""
    return ", ".join(names[:n]) + (" ..." if len(names) > n else "")


__all__ = ["StudyRobot", "scale_link_inertias", "some_names", "urdf_link_inertias"]
