"""Message classes the conversion layer builds, from rclpy or from the rosbags typestore.

The builders never import rclpy themselves: they take a :class:`MessageTypes`, made either from
the ROS 2 Python message packages (:meth:`MessageTypes.from_ros`, in the node) or from the
``rosbags`` typestore of ROS 2 Jazzy (:meth:`MessageTypes.from_rosbags`, in bag tools and tests).
The two differ in ways that matter here:

- rosbags classes are dataclasses that need every field; rclpy classes give defaults. The builders
  therefore always give every field.
- ``float64[]`` and ``uint8[]`` sequences are numpy arrays in rosbags and ``array.array`` in rclpy
  (whose setters refuse numpy arrays): use :meth:`MessageTypes.float64s` / :meth:`MessageTypes.uint8s`.
- ``byte`` fields (``DiagnosticStatus.level``) are ints in rosbags and ``bytes`` in rclpy: take the
  constants from the class (``types.DiagnosticStatus.WARN``).

Readers accept any sequence (``np.asarray`` reads numpy arrays, ``array.array`` and lists alike).
"""

from __future__ import annotations

import array
import dataclasses
import math
from typing import TYPE_CHECKING, Any, Callable, Sequence

import numpy as np

#: ROS type name -> attribute of :class:`MessageTypes`.
TYPE_NAMES = {
    "builtin_interfaces/msg/Time": "Time",
    "builtin_interfaces/msg/Duration": "Duration",
    "std_msgs/msg/Header": "Header",
    "std_msgs/msg/Bool": "Bool",
    "std_msgs/msg/Float64": "Float64",
    "std_msgs/msg/String": "String",
    "std_msgs/msg/ColorRGBA": "ColorRGBA",
    "geometry_msgs/msg/Vector3": "Vector3",
    "geometry_msgs/msg/Vector3Stamped": "Vector3Stamped",
    "geometry_msgs/msg/Point": "Point",
    "geometry_msgs/msg/Point32": "Point32",
    "geometry_msgs/msg/Polygon": "Polygon",
    "geometry_msgs/msg/PolygonStamped": "PolygonStamped",
    "geometry_msgs/msg/Quaternion": "Quaternion",
    "geometry_msgs/msg/Pose": "Pose",
    "geometry_msgs/msg/PoseStamped": "PoseStamped",
    "geometry_msgs/msg/Wrench": "Wrench",
    "geometry_msgs/msg/WrenchStamped": "WrenchStamped",
    "geometry_msgs/msg/Twist": "Twist",
    "geometry_msgs/msg/PoseWithCovariance": "PoseWithCovariance",
    "geometry_msgs/msg/TwistWithCovariance": "TwistWithCovariance",
    "sensor_msgs/msg/JointState": "JointState",
    "sensor_msgs/msg/Imu": "Imu",
    "sensor_msgs/msg/CompressedImage": "CompressedImage",
    "nav_msgs/msg/Odometry": "Odometry",
    "visualization_msgs/msg/Marker": "Marker",
    "visualization_msgs/msg/MarkerArray": "MarkerArray",
    "visualization_msgs/msg/MeshFile": "MeshFile",
    "visualization_msgs/msg/UVCoordinate": "UVCoordinate",
    "diagnostic_msgs/msg/DiagnosticArray": "DiagnosticArray",
    "diagnostic_msgs/msg/DiagnosticStatus": "DiagnosticStatus",
    "diagnostic_msgs/msg/KeyValue": "KeyValue",
}


#: The fields, in their order, of the classes a cycle's messages are built of
#: (:func:`~comanip_ros.conversion.outputs.cycle_messages`): when every one of them takes its fields as
#: positional arguments in this order (rosbags' dataclasses), :attr:`MessageTypes.positional` is True and
#: the builder passes them so, three times faster than by keyword (0.15 against 0.49 us a Vector3, whose
#: generated ``__init__`` is the same); rclpy's classes take keywords only.
POSITIONAL_FIELDS = {
    "Header": ("stamp", "frame_id"),
    "Vector3": ("x", "y", "z"),
    "Vector3Stamped": ("header", "vector"),
    "Point": ("x", "y", "z"),
    "Quaternion": ("x", "y", "z", "w"),
    "Pose": ("position", "orientation"),
    "PoseStamped": ("header", "pose"),
    "Float64": ("data",),
}


def _takes_positional(cls, names: tuple) -> bool:
    """``cls`` is a dataclass whose first fields are ``names``, in this order."""
    if not dataclasses.is_dataclass(cls):
        return False
    return tuple(f.name for f in dataclasses.fields(cls))[:len(names)] == names


class MessageTypes:
    """The message classes as attributes (``types.Vector3Stamped``), plus sequence makers.
    ``positional``: the classes of :data:`POSITIONAL_FIELDS` take those fields positionally."""

    def __init__(self, classes: dict, float64s: Callable[[Sequence[float]], Any],
                 uint8s: Callable[[Sequence[int]], Any], source: str):
        self.classes = dict(classes)
        self.__dict__.update(self.classes)  # plain attributes: looked up on the hot path
        self.float64s, self.uint8s, self.source = float64s, uint8s, source
        self.positional = all(_takes_positional(self.classes.get(name), fields)
                              for name, fields in POSITIONAL_FIELDS.items())

    if TYPE_CHECKING:  # the classes are instance attributes (see __init__); for the type checker only
        def __getattr__(self, name: str) -> Any: ...

    def type_name(self, cls) -> str:
        """The ROS type name (``geometry_msgs/msg/Vector3``) of one of these classes."""
        for full, short in TYPE_NAMES.items():
            if self.classes.get(short) is cls:
                return full
        raise KeyError(cls)

    @classmethod
    def from_rosbags(cls, typestore=None) -> "MessageTypes":
        """Classes of the rosbags typestore (default: ROS 2 Jazzy)."""
        if typestore is None:
            from rosbags.typesys import Stores, get_typestore

            typestore = get_typestore(Stores.ROS2_JAZZY)
        classes = {short: typestore.types[full] for full, short in TYPE_NAMES.items()}
        return cls(classes, lambda v: np.asarray(v, dtype=np.float64), lambda v: np.asarray(v, dtype=np.uint8),
                   "rosbags")

    @classmethod
    def from_ros(cls) -> "MessageTypes":
        """Classes of the installed ROS 2 message packages (needs a ROS environment)."""
        import importlib

        classes = {}
        for full, short in TYPE_NAMES.items():
            package, _, name = full.split("/")
            classes[short] = getattr(importlib.import_module(f"{package}.msg"), name)
        return cls(classes, lambda v: array.array("d", v), lambda v: array.array("B", v), "ros")


# ---------------------------------------------------------------------------- stamps and small types
def seconds_to_stamp(types: MessageTypes, seconds: float):
    sec = math.floor(seconds)
    nanosec = int(round((seconds - sec) * 1e9))
    if nanosec >= 1_000_000_000:
        sec, nanosec = sec + 1, nanosec - 1_000_000_000
    return types.Time(sec=int(sec), nanosec=nanosec)


def header(types: MessageTypes, stamp, frame_id: str):
    return types.Header(stamp=stamp, frame_id=frame_id)


# ---------------------------------------------------------------------------- input values
# What the pipeline reads from its input messages, as plain floats. The bag tools and the node read
# the same values straight from CDR bytes (``conversion.cdr``); these read them from message objects
# (the CDR readers' fallback, the tests).
def wrench_force(msg) -> tuple[float, float, float]:
    """The force (N) of a ``WrenchStamped``, in its sensor frame."""
    f = msg.wrench.force
    return (f.x, f.y, f.z)


def imu_values(msg) -> tuple[tuple, tuple, float]:
    """``(orientation (x, y, z, w), angular velocity (rad/s), orientation_covariance[0])`` of an
    ``Imu``; REP 145 marks a message without orientation by the covariance -1."""
    o, w = msg.orientation, msg.angular_velocity
    cov = msg.orientation_covariance
    return (o.x, o.y, o.z, o.w), (w.x, w.y, w.z), float(cov[0]) if len(cov) else 0.0


def odometry_values(msg) -> tuple[tuple, tuple]:
    """``(pose orientation (x, y, z, w), twist (linear m/s, angular rad/s, in the child frame))`` of
    an ``Odometry``."""
    o, t = msg.pose.pose.orientation, msg.twist.twist
    return (o.x, o.y, o.z, o.w), (t.linear.x, t.linear.y, t.linear.z, t.angular.x, t.angular.y, t.angular.z)


def copy_stamp(types: MessageTypes, stamp):
    """A stamp of ``types`` equal to ``stamp`` (of any message implementation)."""
    return types.Time(sec=int(stamp.sec), nanosec=int(stamp.nanosec))


def _xyz(v) -> list:
    return v.tolist() if isinstance(v, np.ndarray) else [float(c) for c in v]


def vector3(types: MessageTypes, v) -> Any:
    x, y, z = _xyz(v)
    return types.Vector3(x=x, y=y, z=z)


def point(types: MessageTypes, p) -> Any:
    x, y, z = _xyz(p)
    return types.Point(x=x, y=y, z=z)


def quaternion(types: MessageTypes, xyzw) -> Any:
    x, y, z, w = (float(c) for c in xyzw)
    return types.Quaternion(x=x, y=y, z=z, w=w)


def color(types: MessageTypes, r: float, g: float, b: float, a: float = 1.0) -> Any:
    return types.ColorRGBA(r=float(r), g=float(g), b=float(b), a=float(a))


def duration_parts(seconds: float) -> tuple[int, int]:
    """(sec, nanosec) of a Duration of ``seconds`` (s)."""
    sec = math.floor(seconds)
    return int(sec), int(round((seconds - sec) * 1e9))


def duration(types: MessageTypes, seconds: float) -> Any:
    sec, nanosec = duration_parts(seconds)
    return types.Duration(sec=sec, nanosec=nanosec)
