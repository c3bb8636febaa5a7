"""Values -> CDR bytes: every output message of the node and of the output bag, written once.

The node publishes these bytes (rclpy's ``Publisher.publish`` takes ``bytes`` as a serialised
message) and the output bag writes the same bytes (``rosbags`` ``Writer.write(connection, t, data)``):
one path from a cycle's numbers to what either carries. Which topic each message goes to, and when,
is :mod:`comanip_ros.pipeline.outputs`; the messages of :class:`CycleEncoder`'s methods come in the
order of :data:`CYCLE_METRICS`, :data:`TORQUE_METRICS` and :data:`FRICTION_METRICS` (the record's
metrics, whose ``topic`` names the topic: ``comanip_ros.core.metrics``).

The layout is ROS 2's little-endian CDR (encapsulation ``CDR_LE``): a 4-byte encapsulation header,
then the fields in order, each aligned to its size from the start of the payload (strings: a uint32
length that counts the NUL, the bytes, the NUL). The numbers are those
:func:`~comanip_ros.conversion.outputs.ellipsoid_messages` (and the other builders of
:mod:`.outputs`) put in message objects (the same :func:`~comanip_ros.conversion.outputs.output_frame`):
the tests compare the bytes with rosbags' serialisation of those messages (``test/test_pipeline.py``)
and, under ROS, with rclpy's (``test/test_node_ros.py``).

Why written by hand, not generated from the message definitions (rosbags' typestore gives each
type's fields): a serialiser generated field by field walks the message's nested fields in Python
for every message; rosbags' own generated serialiser does, and on top needs the message objects
built. Measured (Talos, one cycle's four messages, 2 busy cores): rosbags' serialiser takes about
29 us for the four messages once built, and building them about 12 us more; the ``struct`` packs here
about 9 us (beside the 11 us of the output frame, which both need): a stamped message of a fixed
frame is one precompiled ``struct.Struct``, and a mesh marker's thousands of points are one array's
bytes, where Point objects cost milliseconds. The node's per-cycle budget at 1 kHz is about 1 ms, the bag
tools' analysis some 100 us per sample: the generic path would cost them both, so the layouts stay
written here, each against rosbags' serialiser in the tests.
"""

from __future__ import annotations

import struct

import numpy as np

from .messages import duration_parts
from .outputs import feasible_polygon, horizontal_polygon

#: The record's metrics (``comanip_ros.core.metrics``) of :meth:`CycleEncoder.cycle`'s messages, in
#: its order; each metric's ``topic`` is the message's topic.
CYCLE_METRICS = ("radii", "axes", "center", "horizontal_area")
#: The same of :meth:`CycleEncoder.feasible` (the torque-limit set).
TORQUE_METRICS = ("torque_horizontal_area", "torque_guaranteed_acceleration", "torque_horizontal_polygon")
#: The same of :meth:`CycleEncoder.friction` (the friction set).
FRICTION_METRICS = ("friction_horizontal_area", "friction_guaranteed_acceleration", "friction_horizontal_polygon",
                    "friction_empty")

_U32 = struct.Struct("<I")
_D3 = struct.Struct("<3d")
_STAMP = struct.Struct("<iI")

_ENCAPSULATION = b"\x00\x01\x00\x00"  # CDR_LE, no options
_FLOAT64 = struct.Struct("<4sd")
_BOOL = struct.Struct("<4s?")


class CycleEncoder:
    """Encodes the messages of one evaluation (:data:`CYCLE_METRICS`: ``~/radii``, ``~/axes``,
    ``~/center``, stamped, in ``frame_id``, and ``~/horizontal_area``) and of its feasible set. The
    frame is fixed, so each message is one precompiled ``struct`` pack."""

    def __init__(self, frame_id: str):
        frame = frame_id.encode("utf-8") + b"\x00"
        # payload: stamp (int32 sec, uint32 nanosec), frame_id length and bytes, then float64s 8-aligned
        pad = -(8 + 4 + len(frame)) % 8
        layout = f"<4siII{len(frame)}s{pad}x"
        self.frame_id = frame_id
        self._frame = (len(frame), frame)
        self._vector3_stamped = struct.Struct(layout + "3d")
        self._pose_stamped = struct.Struct(layout + "7d")
        # PolygonStamped: the header, then a sequence of Point32 (uint32 count, float32 x y z each)
        self._polygon_head = struct.Struct(f"<4siII{len(frame)}s{-(8 + 4 + len(frame)) % 4}xI")

    def vector3_stamped(self, sec: int, nanosec: int, x: float, y: float, z: float) -> bytes:
        """``geometry_msgs/Vector3Stamped``."""
        return self._vector3_stamped.pack(_ENCAPSULATION, sec, nanosec, *self._frame, x, y, z)

    def pose_stamped(self, sec: int, nanosec: int, position, orientation) -> bytes:
        """``geometry_msgs/PoseStamped``: position (x, y, z), orientation (x, y, z, w)."""
        return self._pose_stamped.pack(_ENCAPSULATION, sec, nanosec, *self._frame, *position, *orientation)

    @staticmethod
    def float64(value: float) -> bytes:
        """``std_msgs/Float64``."""
        return _FLOAT64.pack(_ENCAPSULATION, value)

    def feasible(self, result, scale: float) -> tuple[bytes, bytes, bytes]:
        """The messages of :data:`TORQUE_METRICS` (``~/feasible/horizontal_area``,
        ``~/feasible/guaranteed_acceleration``, ``~/feasible/horizontal_polygon``) of a cycle's torque-limit set
        (:func:`~comanip_ros.conversion.outputs.feasible_messages`), ``scale`` as the markers'."""
        z = result.ellipsoid.feasible
        h = z.horizontal
        points = feasible_polygon(z, result.rotation, result.com, scale)
        stamp = result.stamp
        head = self._polygon_head.pack(_ENCAPSULATION, int(stamp.sec), int(stamp.nanosec), *self._frame, len(points))
        return (_FLOAT64.pack(_ENCAPSULATION, float(h.area)),
                _FLOAT64.pack(_ENCAPSULATION, float(h.guaranteed_acceleration)),
                head + points.astype("<f4").tobytes())

    def friction(self, numbers, scale: float) -> tuple[bytes, bytes, bytes, bytes]:
        """The messages of :data:`FRICTION_METRICS` of a friction set (``numbers``: a
        :class:`~comanip_ros.pipeline.friction.FrictionNumbers`; as
        :func:`~comanip_ros.conversion.outputs.friction_messages`)."""
        points = horizontal_polygon(numbers.vertices, numbers.center, numbers.rotation, numbers.com, scale)
        stamp = numbers.stamp
        head = self._polygon_head.pack(_ENCAPSULATION, int(stamp.sec), int(stamp.nanosec), *self._frame, len(points))
        return (_FLOAT64.pack(_ENCAPSULATION, float(numbers.area)),
                _FLOAT64.pack(_ENCAPSULATION, float(numbers.guaranteed_acceleration)),
                head + points.astype("<f4").tobytes(), _BOOL.pack(_ENCAPSULATION, bool(numbers.empty)))

    def cycle(self, result) -> tuple[bytes, bytes, bytes, bytes]:
        """The messages of :data:`CYCLE_METRICS` (radii, axes, center, horizontal_area) of a
        :class:`~comanip_ros.pipeline.pipeline.CycleResult`, stamped with its joint state's stamp."""
        (r1, r2, r3), quaternion, (cx, cy, cz) = result.output  # (the cycle's, computed once)
        stamp = result.stamp
        sec, nanosec = int(stamp.sec), int(stamp.nanosec)
        return (self._vector3_stamped.pack(_ENCAPSULATION, sec, nanosec, *self._frame, r1, r2, r3),
                self._pose_stamped.pack(_ENCAPSULATION, sec, nanosec, *self._frame, *result.com.tolist(), *quaternion),
                self._vector3_stamped.pack(_ENCAPSULATION, sec, nanosec, *self._frame, cx, cy, cz),
                _FLOAT64.pack(_ENCAPSULATION, float(result.ellipsoid.horizontal_area)))


class _Writer:
    """Little-endian CDR into a bytearray, each value aligned to its size from the payload's start."""

    __slots__ = ("buf",)

    def __init__(self):
        self.buf = bytearray(_ENCAPSULATION)

    def align(self, size: int) -> None:
        self.buf += b"\x00" * (-(len(self.buf) - 4) % size)

    def pack(self, size: int, fmt: struct.Struct, *values) -> None:
        self.align(size)
        self.buf += fmt.pack(*values)

    def string(self, text: str) -> None:
        data = text.encode("utf-8") + b"\x00"
        self.pack(4, _U32, len(data))
        self.buf += data

    def stamp(self, stamp) -> None:
        self.pack(4, _STAMP, int(stamp.sec), int(stamp.nanosec))

    def array(self, values: np.ndarray, dtype: str, size: int) -> None:
        """A sequence of fixed-size structs of ``size``-byte numbers (the rows of ``values``)."""
        self.pack(4, _U32, len(values))
        if len(values):
            self.align(size)
            self.buf += np.ascontiguousarray(values, dtype=dtype).tobytes()


_F4 = struct.Struct("<4f")
_I3 = struct.Struct("<3i")
_DURATION = struct.Struct("<iI")
_7D = struct.Struct("<7d")


def marker_array_bytes(markers) -> bytes:
    """``visualization_msgs/MarkerArray`` of a :class:`~comanip_ros.conversion.outputs.MarkerSet`
    as serialised bytes (the same message :func:`~comanip_ros.conversion.outputs.marker_array` builds):
    the points and colours are written as the arrays' bytes."""
    w = _Writer()
    w.pack(4, _U32, len(markers.specs))
    for m in markers.specs:
        stamp = markers.stamp if m.stamp is None else m.stamp
        w.stamp(stamp)
        w.string(markers.frame_id)
        w.string(m.ns)
        w.pack(4, _I3, 0, m.kind, m.action)
        w.pack(8, _7D, *m.position, *m.orientation)
        w.pack(8, _D3, *m.scale)
        w.pack(4, _F4, *m.rgba)
        w.pack(4, _DURATION, *duration_parts(m.lifetime))
        w.buf += b"\x00"  # frame_locked
        w.array(m.points, "<f8", 8)
        w.array(m.colors, "<f4", 4)
        w.string("")  # texture_resource
        w.stamp(stamp)  # texture: CompressedImage (header, format, data)
        w.string("")
        w.string("")
        w.pack(4, _U32, 0)
        w.pack(4, _U32, 0)  # uv_coordinates
        w.string(m.text)
        w.string("")  # mesh_resource
        w.string("")  # mesh_file: filename, data
        w.pack(4, _U32, 0)
        w.buf += b"\x00"  # mesh_use_embedded_materials
    return bytes(w.buf)


def diagnostic_array_bytes(msg) -> bytes:
    """``diagnostic_msgs/DiagnosticArray`` of a DiagnosticArray message object (rclpy's or rosbags':
    :func:`~comanip_ros.conversion.outputs.diagnostic_array`) as serialised bytes. (At
    ``diagnostics_rate``, not on the per-cycle path: read from the message object, so that the node and
    the output bag write the same bytes whichever classes the pipeline builds with.)"""
    w = _Writer()
    w.stamp(msg.header.stamp)
    w.string(msg.header.frame_id)
    w.pack(4, _U32, len(msg.status))
    for status in msg.status:
        level = status.level
        w.buf.append(level[0] if isinstance(level, bytes) else int(level))  # rclpy: bytes; rosbags: int
        w.string(status.name)
        w.string(status.message)
        w.string(status.hardware_id)
        w.pack(4, _U32, len(status.values))
        for kv in status.values:
            w.string(kv.key)
            w.string(kv.value)
    return bytes(w.buf)


__all__ = ["CYCLE_METRICS", "FRICTION_METRICS", "TORQUE_METRICS", "CycleEncoder", "diagnostic_array_bytes",
           "marker_array_bytes"]
