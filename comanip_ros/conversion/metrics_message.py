"""The stamped message of one cycle (``comanip_ros/msg/BalanceMetrics``): its fields, bytes and message objects.

:func:`metrics_fields` gathers what the message carries of one evaluation: the record's metrics by name
(:func:`~comanip_ros.conversion.values.cycle_values` in the output frame; ``comanip_ros.core.metrics``
lists them, ``message=True``), the balance level, the feasible set evaluated with its numbers (NaN where
a set was not evaluated) and, for the friction set, the stamp of the cycle it was computed for. Two
writers take the fields: :func:`metrics_bytes`, the message's CDR bytes (the node's ``~/metrics``, the
output bag; checked against rosbags' serialiser of the same message in ``test/test_metrics_message.py``),
and :func:`metrics_message`, a message object of a given class (rclpy's, for the evaluate service's
response, or rosbags'). ROS-free.

The message definition is the package's ``msg/BalanceMetrics.msg`` (:data:`MSG_DEFINITION`, read from
the package's data so that the bag tools can register it with rosbags where ROS is absent). Units are the
record's: accelerations m/s^2, areas (m/s^2)^2, volumes (m/s^2)^3, positions m.
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass, field
from importlib import resources
from typing import Optional, Sequence

import numpy as np

from ..core.feasible_set import FeasibleSet

MSGTYPE = "comanip_ros/msg/BalanceMetrics"
#: The ``level`` constants (as diagnostic_msgs/DiagnosticStatus's).
LEVELS = {"OK": 0, "WARN": 1, "ERROR": 2}
#: The ``feasible_set`` constants.
FEASIBLE_SET_CODES = {FeasibleSet.NONE: 0, FeasibleSet.TORQUE: 1, FeasibleSet.FRICTION: 2}
#: The torque-limit set's scalar fields, in the message's order.
TORQUE_FIELDS = ("torque_horizontal_area", "torque_guaranteed_acceleration", "torque_level_cut_area",
                 "torque_level_cut_guaranteed_acceleration", "s_in", "s_out", "torque_volume")
#: The friction set's float64 fields, in the message's order.
FRICTION_FIELDS = ("friction_horizontal_area", "friction_guaranteed_acceleration", "friction_level_cut_area",
                   "friction_level_cut_guaranteed_acceleration")
_NAN = math.nan
_NO_POLYGON = np.zeros((0, 2))


def msg_definition(name: str = "BalanceMetrics.msg") -> str:
    """The text of one of the package's interface definitions (``msg/`` or ``srv/``, shipped in the package)."""
    folder = "srv" if name.endswith(".srv") else "msg"
    return resources.files("comanip_ros").joinpath("interfaces").joinpath(folder).joinpath(name).read_text(
        encoding="utf-8")


@dataclass
class MetricsFields:
    """Every field of one ``BalanceMetrics``, as plain values in the message's order (vectors in the output
    frame; polygons ``(n, 2)`` world x y, absolute accelerations)."""

    sec: int
    nanosec: int
    frame_id: str
    radii: Sequence[float]
    axes: Sequence[float]  # x y z w
    center: Sequence[float]
    com: Sequence[float]
    horizontal_area: float
    volume: float
    contacts: tuple[str, ...]
    base_orientation: str
    level: int
    feasible_set: int
    torque: tuple[float, ...] = (_NAN,) * len(TORQUE_FIELDS)
    torque_horizontal_polygon: np.ndarray = field(default_factory=lambda: _NO_POLYGON)
    friction_sec: int = 0
    friction_nanosec: int = 0
    friction: tuple[float, ...] = (_NAN,) * len(FRICTION_FIELDS)
    friction_empty: bool = False
    friction_most_violated: str = ""
    friction_horizontal_polygon: np.ndarray = field(default_factory=lambda: _NO_POLYGON)
    friction_lp_count: int = 0


def metrics_fields(values: dict, *, stamp, frame_id: str, com: Sequence[float], base_orientation: str, level: str,
                   feasible_set, torque_polygon: Optional[np.ndarray] = None, friction=None) -> MetricsFields:
    """The message's fields of one cycle.

    :param values: :func:`~comanip_ros.conversion.values.cycle_values` of the cycle in the output frame,
        with ``contacts`` (and, with the torque-limit set, its numbers; with a friction set, its numbers).
    :param stamp: the joint state's stamp (``sec``, ``nanosec``); ``frame_id``: the output frame.
    :param com: the CoM in the output frame (m).
    :param level: ``OK``, ``WARN`` or ``ERROR``; ``feasible_set``: the set evaluated.
    :param torque_polygon: the torque-limit set's horizontal projection's vertices (n x 2, world).
    :param friction: the friction set's numbers (``pipeline.friction.FrictionNumbers``: its ``stamp``, the
        cycle's it belongs to, and its ``vertices``), or None (none yet).
    """
    kind = FeasibleSet(feasible_set)
    contacts = tuple(c for c in values["contacts"].split("|") if c)
    fields = MetricsFields(int(stamp.sec), int(stamp.nanosec), frame_id, values["radii"], values["axes"],
                           values["center"], com, values["horizontal_area"], values["volume"], contacts,
                           base_orientation, LEVELS[level], FEASIBLE_SET_CODES[kind])
    if kind == FeasibleSet.TORQUE:
        fields.torque = tuple(float(values.get(name, _NAN)) for name in TORQUE_FIELDS)
        if torque_polygon is not None:
            fields.torque_horizontal_polygon = np.asarray(torque_polygon, dtype=float).reshape(-1, 2)
    if kind == FeasibleSet.FRICTION and friction is not None:
        fields.friction_sec, fields.friction_nanosec = int(friction.stamp.sec), int(friction.stamp.nanosec)
        fields.friction = tuple(float(values.get(name, _NAN)) for name in FRICTION_FIELDS)
        fields.friction_empty = bool(values["friction_empty"])
        fields.friction_most_violated = values["friction_most_violated"]
        fields.friction_horizontal_polygon = np.asarray(friction.vertices, dtype=float).reshape(-1, 2)
        fields.friction_lp_count = int(friction.lp_count)
    return fields


# ---------------------------------------------------------------------------- CDR bytes
_ENCAPSULATION = b"\x00\x01\x00\x00"  # CDR_LE, no options
_STAMP = struct.Struct("<4siI")
_VECTORS = struct.Struct("<15d")  # radii, axes (x y z w), center, com, horizontal_area, volume
_CODES = struct.Struct("<BB")


class _Writer:
    """Little-endian CDR from payload offset ``size``: each primitive aligned to its size from the start of
    the payload (after the 4-byte encapsulation header)."""

    __slots__ = ("parts", "size")

    def __init__(self, size: int = 0) -> None:
        self.parts: list[bytes] = []
        self.size = size

    def align(self, n: int) -> None:
        pad = -self.size % n
        if pad:
            self.parts.append(b"\x00" * pad)
            self.size += pad

    def pack(self, fmt: str, align: int, *values) -> None:
        self.align(align)
        data = struct.pack("<" + fmt, *values)
        self.parts.append(data)
        self.size += len(data)

    def string(self, text: str) -> None:
        data = text.encode("utf-8") + b"\x00"
        self.pack("I", 4, len(data))
        self.parts.append(data)
        self.size += len(data)

    def polygon(self, vertices: np.ndarray) -> None:
        """A ``geometry_msgs/Vector3[]`` of the vertices (z = 0)."""
        self.pack("I", 4, len(vertices))
        if len(vertices):
            points = np.zeros((len(vertices), 3), dtype="<f8")
            points[:, :2] = vertices
            self.align(8)
            data = points.tobytes()
            self.parts.append(data)
            self.size += len(data)

    def bytes(self) -> bytes:
        return b"".join(self.parts)


#: What a cycle's message says the same as the last one's (its frame, contacts, base source), written
#: once: ``{(frame_id, contacts, base_orientation): (frame bytes, contacts and base bytes, offset after)}``.
_HEADS: dict = {}
#: The tail of a message without a feasible set (NaNs, empty polygons, a zero stamp), by offset modulo 8.
_EMPTY_TAILS: dict = {}


def _head(frame_id: str, contacts: tuple, base_orientation: str) -> tuple[bytes, bytes, int]:
    key = (frame_id, contacts, base_orientation)
    head = _HEADS.get(key)
    if head is None:
        w = _Writer(8)  # after the stamp
        w.string(frame_id)
        w.align(8)
        frame, w.parts = b"".join(w.parts), []
        w.size += _VECTORS.size
        w.pack("I", 4, len(contacts))
        for name in contacts:
            w.string(name)
        w.string(base_orientation)
        head = frame, w.bytes(), w.size + _CODES.size
        if len(_HEADS) > 64:  # contact sets and frames are few; a changing base source adds a handful
            _HEADS.clear()
        _HEADS[key] = head
    return head


def _tail(f: MetricsFields, offset: int) -> bytes:
    """The feasible sets' part, from payload ``offset``."""
    w = _Writer(offset)
    w.pack("7d", 8, *f.torque)
    w.polygon(f.torque_horizontal_polygon)
    w.pack("iI", 4, f.friction_sec, f.friction_nanosec)
    w.pack("4d", 8, *f.friction)
    w.pack("?", 1, f.friction_empty)
    w.string(f.friction_most_violated)
    w.polygon(f.friction_horizontal_polygon)
    w.pack("I", 4, f.friction_lp_count)
    return w.bytes()


def metrics_bytes(f: MetricsFields) -> bytes:
    """The CDR bytes of the message (``rclpy`` publishes them as a serialised message, the output bag writes
    them). What repeats from cycle to cycle (the frame, the contacts, the base source; without a feasible
    set, the whole tail) is written once and kept."""
    frame, contacts, offset = _head(f.frame_id, f.contacts, f.base_orientation)
    if f.feasible_set == FEASIBLE_SET_CODES[FeasibleSet.NONE]:
        tail = _EMPTY_TAILS.get(offset % 8)
        if tail is None:
            tail = _EMPTY_TAILS[offset % 8] = _tail(MetricsFields(0, 0, "", (), (), (), (), 0.0, 0.0, (), "", 0, 0),
                                                    offset)
    else:
        tail = _tail(f, offset)
    return b"".join((_STAMP.pack(_ENCAPSULATION, f.sec, f.nanosec), frame,
                     _VECTORS.pack(*f.radii, *f.axes, *f.center, *f.com, f.horizontal_area, f.volume), contacts,
                     _CODES.pack(f.level, f.feasible_set), tail))


# ---------------------------------------------------------------------------- message objects
def metrics_message(cls, f: MetricsFields, types):
    """A message object of ``cls`` (rclpy's ``comanip_ros.msg.BalanceMetrics`` or a rosbags class) with the
    fields; ``types``: the :class:`~comanip_ros.conversion.messages.MessageTypes` of its nested messages."""
    return cls(**{  # (rosbags' classes need every field; rclpy's take them as keywords too)
        "header": types.Header(stamp=types.Time(sec=f.sec, nanosec=f.nanosec), frame_id=f.frame_id),
        "radii": np.array(f.radii, dtype=float),
        "axes": types.Quaternion(x=float(f.axes[0]), y=float(f.axes[1]), z=float(f.axes[2]), w=float(f.axes[3])),
        "center": types.Vector3(x=float(f.center[0]), y=float(f.center[1]), z=float(f.center[2])),
        "com": types.Point(x=float(f.com[0]), y=float(f.com[1]), z=float(f.com[2])),
        "horizontal_area": float(f.horizontal_area), "volume": float(f.volume), "contacts": list(f.contacts),
        "base_orientation": f.base_orientation, "level": f.level, "feasible_set": f.feasible_set,
        **{name: float(value) for name, value in zip(TORQUE_FIELDS, f.torque)},
        "torque_horizontal_polygon": _vectors(types, f.torque_horizontal_polygon),
        "friction_stamp": types.Time(sec=f.friction_sec, nanosec=f.friction_nanosec),
        **{name: float(value) for name, value in zip(FRICTION_FIELDS, f.friction)},
        "friction_empty": bool(f.friction_empty), "friction_most_violated": f.friction_most_violated,
        "friction_horizontal_polygon": _vectors(types, f.friction_horizontal_polygon),
        "friction_lp_count": int(f.friction_lp_count),
    })


def _vectors(types, vertices: np.ndarray) -> list:
    return [types.Vector3(x=float(x), y=float(y), z=0.0) for x, y in np.asarray(vertices).reshape(-1, 2)]


__all__ = ["FEASIBLE_SET_CODES", "FRICTION_FIELDS", "LEVELS", "MSGTYPE", "MetricsFields", "TORQUE_FIELDS",
           "metrics_bytes", "metrics_fields", "metrics_message", "msg_definition"]
