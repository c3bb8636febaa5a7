"""The base orientation (and twist) the evaluation uses, and where it came from.

The horizontal area depends on the base tilt, so this is reported in the diagnostics. In order of
preference (``base_orientation: auto``):

1. ``odometry``: ``nav_msgs/Odometry`` pose orientation and twist (twist in the child frame, the base).
2. ``imu``: ``sensor_msgs/Imu`` orientation and angular velocity (the IMU frame taken as the base's).
3. ``contacts``: estimated from the contacts in force: the mean normal of the flat feet taken as
   vertical, or else the plane through three or more point contacts taken as horizontal.
4. ``level``: the base assumed level (identity).

The estimated orientations leave the yaw at zero (the minimal rotation that levels the base):
the horizontal area does not depend on yaw. Without odometry the base twist is zero before the
velocity projection ``v <- P v``, which then gives the base the twist the stance contacts allow.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional

import numpy as np
import pinocchio as pin

from ..conversion.outputs import rotation_to_quaternion
from ..core.contacts import Contact
from ..core.model import RobotModel
from .joints import MAX_ABS

_IDENTITY_QUAT = (0.0, 0.0, 0.0, 1.0)


@dataclass
class BaseState:
    quaternion: tuple = _IDENTITY_QUAT  # world from base, (x, y, z, w)
    twist: Optional[np.ndarray] = None  # (6,) linear, angular in the base frame; None: unknown
    source: str = "level"
    detail: str = "assumed level"
    rotation: np.ndarray = None  # type: ignore[assignment]  # world from base (3x3): None makes it from the quaternion
    #: the free-flyer part of q: base at the origin, this orientation (read-only; an array, which a cycle
    #: copies into q three times faster than a tuple)
    pose: np.ndarray = None  # type: ignore[assignment]

    def __post_init__(self) -> None:
        if self.rotation is None:
            x, y, z, w = self.quaternion
            self.rotation = pin.Quaternion(w, x, y, z).normalized().matrix()
        pose = np.array((0.0, 0.0, 0.0, *self.quaternion))
        pose.setflags(write=False)
        self.pose = pose


class _Measured:
    """A base measurement (odometry or IMU) and its time ``stamp`` (s). Its :class:`BaseState` (a
    rotation matrix, the pose and twist arrays) is made when first read, once: a measurement
    replaced before an evaluation reads it (the node's at ``max_rate``, an IMU faster than the
    joints) costs only its checks. Immutable once made (read-ahead samples share it)."""

    __slots__ = ("_args", "_state", "stamp")

    def __init__(self, quaternion: tuple, twist: tuple, source: str, detail: str, stamp: float):
        self._args = quaternion, twist, source, detail
        self._state: Optional[BaseState] = None
        self.stamp = stamp

    @property
    def state(self) -> BaseState:
        state = self._state
        if state is None:
            quaternion, twist, source, detail = self._args
            state = self._state = BaseState(quaternion, np.array(twist, dtype=float), source, detail)
        return state


class BaseEstimator:
    def __init__(self, robot: RobotModel, mode: str = "auto", timeout: float = 0.5,
                 have_odometry: bool = False, have_imu: bool = False):
        self.robot = robot
        self.mode = mode
        self.timeout = timeout
        self.have_odometry, self.have_imu = have_odometry, have_imu
        self._odometry: Optional[_Measured] = None
        self._imu: Optional[_Measured] = None
        self._data = robot.model.createData()
        self.rejected = 0

    # ------------------------------------------------------------------ measurements
    def on_odometry_values(self, orientation: tuple, twist: tuple, now: float) -> bool:
        """Odometry's pose orientation (x, y, z, w) and twist (linear, angular; child frame).
        False (counted) when unusable: a zero or non-finite quaternion, a non-finite twist or one
        with a component beyond :data:`~comanip_ros.pipeline.joints.MAX_ABS`."""
        quat = _unit_quaternion(*orientation)
        if quat is None or not _plausible(twist):
            self.rejected += 1
            return False
        self._odometry = _Measured(quat, tuple(twist), "odometry", "nav_msgs/Odometry", now)  # (a copy: read later)
        return True

    def on_imu_values(self, orientation: tuple, angular_velocity: tuple, orientation_covariance0: float,
                      now: float) -> bool:
        """An Imu's orientation (x, y, z, w), angular velocity (rad/s) and first orientation
        covariance entry. False (counted) without a usable orientation, or with a non-finite
        angular velocity or one with a component beyond :data:`~comanip_ros.pipeline.joints.MAX_ABS`."""
        if orientation_covariance0 == -1.0:  # REP 145: no orientation estimate in this message
            self.rejected += 1
            return False
        quat = _unit_quaternion(*orientation)
        if quat is None or not _plausible(angular_velocity):
            self.rejected += 1
            return False
        self._imu = _Measured(quat, (0.0, 0.0, 0.0, *angular_velocity), "imu", "sensor_msgs/Imu", now)
        return True

    @property
    def measurements(self) -> tuple:
        """The latest odometry and IMU measurements (immutable; None when none yet)."""
        return self._odometry, self._imu

    def set_measurements(self, measurements: tuple) -> None:
        """Restore measurements taken with :attr:`measurements` (bag workers replaying a state)."""
        self._odometry, self._imu = measurements

    # ------------------------------------------------------------------ estimate
    def estimate(self, q: np.ndarray, contacts: tuple[Contact, ...], now: float) -> BaseState:
        """The base state for the joints in ``q`` (base part ignored) and the active contacts."""
        if not self.robot.floating_base:
            return _FIXED
        order = ("odometry", "imu", "contacts", "level") if self.mode == "auto" else (self.mode,)
        for source in order:
            measured = self._odometry if source == "odometry" else self._imu if source == "imu" else None
            if measured is not None and now - measured.stamp <= self.timeout:
                return measured.state
            if source == "contacts":
                state = self._from_contacts(q, contacts)
                if state is not None:
                    return state
        if self.mode in ("odometry", "imu"):
            return BaseState(detail=f"assumed level: no fresh {self.mode} message")
        return _LEVEL

    def _from_contacts(self, q: np.ndarray, contacts) -> Optional[BaseState]:
        if not contacts:
            return None
        model, data = self.robot.model, self._data
        q_level = q.copy()
        q_level[:7] = (0, 0, 0, 0, 0, 0, 1)
        pin.framesForwardKinematics(model, data, q_level)
        surfaces = [c for c in contacts if c.kind == "surface"]
        if surfaces:
            normals = [data.oMf[self.robot.frame_id(c.frame)].rotation[:, 2] for c in surfaces]
            normal = np.mean(normals, axis=0)
            detail = f"flat {'foot' if len(surfaces) == 1 else 'feet'} {', '.join(c.frame for c in surfaces)} level"
        else:
            points = np.array([data.oMf[self.robot.frame_id(c.frame)].translation for c in contacts])
            if len(points) < 3:
                return None
            centroid = points.mean(axis=0)
            _, s, Vt = np.linalg.svd(points - centroid)
            if s[1] < 1e-6 * max(s[0], 1e-12):  # collinear: no plane
                return None
            normal = Vt[2]
            if normal @ (-centroid) < 0:  # the base is above its feet
                normal = -normal
            detail = f"plane of {len(points)} point contacts horizontal"
        norm = np.linalg.norm(normal)
        if not norm > 1e-9:
            return None
        R = _rotation_onto_z(normal / norm)
        # Not pin.Quaternion(R): eigenpy's quaternion-from-matrix constructor leaks 80 B a call
        # (eigenpy 3.x with Pinocchio 3.7 and 4.x), 0.3 GB an hour at 1 kHz.
        return BaseState(rotation_to_quaternion(R), None, "contacts", detail, R)


_FIXED = BaseState(source="fixed", detail="fixed base")
_LEVEL = BaseState()


def _plausible(values: tuple) -> bool:
    """Finite, each at most :data:`MAX_ABS` in magnitude (m/s, rad/s), as joint velocities."""
    for x in values:  # (a loop: a generator in all() took as long as the rest of an IMU message's taking)
        if not -MAX_ABS <= x <= MAX_ABS:  # NaN fails
            return False
    return True


def _unit_quaternion(x, y, z, w) -> Optional[tuple]:
    n = math.sqrt(x * x + y * y + z * z + w * w)
    if not (math.isfinite(n) and n > 1e-6):
        return None
    return (x / n, y / n, z / n, w / n)


def _rotation_onto_z(n: np.ndarray) -> np.ndarray:
    """The minimal rotation R with R n = e_z (Rodrigues)."""
    z = np.array([0.0, 0.0, 1.0])
    axis = np.cross(n, z)
    s, c = np.linalg.norm(axis), float(n @ z)
    if s < 1e-12:
        return np.eye(3) if c > 0 else np.diag([1.0, -1.0, -1.0])
    k = axis / s
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + s * K + (1 - c) * K @ K


__all__ = ["BaseEstimator", "BaseState"]
