"""The per-cycle output messages as CDR bytes, for publishing serialised at 1 kHz.

Building four rclpy message objects per cycle costs more than the evaluation's Python around
Pinocchio (each field setter is a Python call); publishing bytes skips that: rclpy's
``Publisher.publish`` takes ``bytes`` as a serialised message. The layout is ROS 2's little-endian
CDR (encapsulation ``CDR_LE``): a 4-byte encapsulation header, then the fields in order, each
aligned to its size from the start of the payload (strings: a uint32 length that counts the NUL,
the bytes, the NUL).

The numbers are those :func:`~comanip_ros.conversion.outputs.ellipsoid_messages` puts in the
messages (the same :func:`~comanip_ros.conversion.outputs.output_frame`): the tests compare the
bytes with rosbags' and rclpy's serialisation of those messages.
"""

from __future__ import annotations

import struct

from .outputs import feasible_polygon, horizontal_polygon, output_frame

_ENCAPSULATION = b"\x00\x01\x00\x00"  # CDR_LE, no options
_FLOAT64 = struct.Struct("<4sd")
_BOOL = struct.Struct("<4s?")


class CycleEncoder:
    """Encodes ``~/radii``, ``~/axes``, ``~/center`` (stamped, in ``frame_id``) and
    ``~/horizontal_area`` of one evaluation. The frame is fixed, so each message is one
    precompiled ``struct`` pack."""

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
        """``(~/feasible/horizontal_area, ~/feasible/guaranteed_acceleration,
        ~/feasible/horizontal_polygon)`` of a cycle's torque-limit set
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
        """The friction set's :func:`~comanip_ros.conversion.outputs.friction_messages`."""
        points = horizontal_polygon(numbers.vertices, numbers.center, numbers.rotation, numbers.com, scale)
        stamp = numbers.stamp
        head = self._polygon_head.pack(_ENCAPSULATION, int(stamp.sec), int(stamp.nanosec), *self._frame, len(points))
        return (_FLOAT64.pack(_ENCAPSULATION, float(numbers.area)),
                _FLOAT64.pack(_ENCAPSULATION, float(numbers.guaranteed_acceleration)),
                head + points.astype("<f4").tobytes(), _BOOL.pack(_ENCAPSULATION, bool(numbers.empty)))

    def cycle(self, result) -> tuple[bytes, bytes, bytes, bytes]:
        """``(radii, axes, center, horizontal_area)`` of a
        :class:`~comanip_ros.pipeline.pipeline.CycleResult`, stamped with its joint state's stamp."""
        (r1, r2, r3), quaternion, (cx, cy, cz) = output_frame(result.ellipsoid, result.rotation)
        stamp = result.stamp
        sec, nanosec = int(stamp.sec), int(stamp.nanosec)
        return (self._vector3_stamped.pack(_ENCAPSULATION, sec, nanosec, *self._frame, r1, r2, r3),
                self._pose_stamped.pack(_ENCAPSULATION, sec, nanosec, *self._frame, *result.com.tolist(), *quaternion),
                self._vector3_stamped.pack(_ENCAPSULATION, sec, nanosec, *self._frame, cx, cy, cz),
                _FLOAT64.pack(_ENCAPSULATION, float(result.ellipsoid.horizontal_area)))


__all__ = ["CycleEncoder"]
