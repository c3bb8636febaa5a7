"""CDR bytes -> values: the input messages read straight from their bytes, on the 1 kHz paths of the
node and the bag tools (the outputs are written by :mod:`.encode`).

``rosbags``' generic deserialiser
builds every nested message object: about 24 us for a 32-joint JointState and 9 us for a
WrenchStamped, as much as an evaluation for the messages of one sample (rclpy's is no faster). The
decoders here read the little-endian CDR layout directly and return only what the pipeline reads:
:class:`ValueDecoder` the values of ``conversion.messages`` (``wrench_force``, ``imu_values``,
``odometry_values``, a Bool's state) in well under a microsecond, and :class:`JointStateDecoder` a
JointState sample. For a JointState it reads: header (stamp, frame_id), ``name`` (string sequence),
``position``, ``velocity``, ``effort`` (float64 sequences, 8-byte aligned from the start of the
payload). A stream repeats the same name list in every message, so the name block is compared as
bytes with the previous message's and decoded only when it changes. Anything else (big-endian data,
a truncated or inconsistent message) falls back to the given store's deserialiser (rosbags', or
rclpy's in the node), which raises its own error for a corrupt message. Tests compare both on real
bags and on byte-mutated messages.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass
from typing import Any, Callable, Optional

import numpy as np

from .messages import imu_values, odometry_values, wrench_force

_U32 = struct.Struct("<I")
_HEADER = struct.Struct("<iII")  # stamp sec, nanosec, frame_id length
_D3 = struct.Struct("<3d")
_D4 = struct.Struct("<4d")
_D6 = struct.Struct("<6d")
_D1 = struct.Struct("<d")
_STAMP = struct.Struct("<iI")
#: CDR_LE, the one little-endian encapsulation rosbags reads (it refuses PL_CDR_LE, 0x0003).
_LITTLE_ENDIAN_CDR = b"\x00\x01"


class Stamp:
    __slots__ = ("sec", "nanosec")

    def __init__(self, sec: int, nanosec: int):
        self.sec, self.nanosec = sec, nanosec


class _Header:
    __slots__ = ("stamp", "frame_id")

    def __init__(self, stamp: Stamp, frame_id: str):
        self.stamp, self.frame_id = stamp, frame_id


class JointStateSample:
    """The fields of a JointState the pipeline reads (same attribute names as the message).
    Plain slotted classes: one is made per sample, at 1 kHz."""

    __slots__ = ("header", "name", "position", "velocity", "effort")

    def __init__(self, header: _Header, name: tuple, position: np.ndarray, velocity: np.ndarray,
                 effort: np.ndarray):
        self.header, self.name = header, name
        self.position, self.velocity, self.effort = position, velocity, effort


_EMPTY = np.empty(0)
_EMPTY.flags.writeable = False


def _string_end(raw: bytes, pos: int) -> int:
    """End of the CDR string whose length field is at ``pos`` (4-aligned), checked as rosbags does:
    length at least 1 (the terminator), inside the buffer, terminated by a zero byte."""
    (length,) = _U32.unpack_from(raw, pos)
    end = pos + 4 + length
    if not length or end > len(raw) or raw[end - 1]:
        raise ValueError("bad CDR string")
    return end


def _check_end(raw: bytes, pos: int) -> None:
    """rosbags refuses a message followed by more than 3 bytes (its size does not match)."""
    if pos + 3 < len(raw):
        raise ValueError("CDR message size mismatch")


def _float64_sequence(raw: bytes, pos: int, end: int) -> tuple[int, int, int]:
    """``(offset, count, next offset)`` of the float64 sequence whose length field is at ``pos``."""
    pos += (-(pos - 4)) % 4
    (n,) = _U32.unpack_from(raw, pos)
    pos += 4
    if not n:
        return pos, 0, pos
    pos += (-(pos - 4)) % 8
    if pos + 8 * n > end:
        raise ValueError("truncated JointState")
    return pos, n, pos + 8 * n


def _float64s(raw: bytes, offset: int, count: int) -> np.ndarray:
    """A read-only view of ``raw``."""
    return np.frombuffer(raw, dtype="<f8", count=count, offset=offset) if count else _EMPTY


@dataclass
class JointStateBlock:
    """Messages of one JointState stream decoded at once: those at ``rows`` (indices into the list
    given) share the first one's layout (names, frame_id, array lengths) and are here, the others
    are left to :meth:`JointStateDecoder.decode`. Arrays have one row per decoded message."""

    rows: np.ndarray
    names: tuple
    sec: np.ndarray
    nanosec: np.ndarray
    position: np.ndarray  # (rows, names)
    velocity: np.ndarray  # (rows, names), or (rows, 0) when the messages have none


class JointStateDecoder:
    def __init__(self, typestore, msgtype: str = "sensor_msgs/msg/JointState"):
        self._typestore = typestore
        self._msgtype = msgtype
        self._names_block = b""
        self._names: tuple = ()
        #: (offset, count) of position, velocity, effort in the last message read
        self.layout: Optional[tuple[tuple[int, int], tuple[int, int], tuple[int, int]]] = None
        self.fallbacks = 0

    def decode(self, raw) -> JointStateSample:
        raw = bytes(raw)
        if raw[:2] == _LITTLE_ENDIAN_CDR:
            try:
                return self._decode_le(raw)
            except (struct.error, ValueError, IndexError, UnicodeDecodeError):
                pass
        self.fallbacks += 1
        msg = self._typestore.deserialize_cdr(raw, self._msgtype)
        return JointStateSample(_Header(Stamp(msg.header.stamp.sec, msg.header.stamp.nanosec), msg.header.frame_id),
                                tuple(msg.name), np.asarray(msg.position, dtype=float),
                                np.asarray(msg.velocity, dtype=float), np.asarray(msg.effort, dtype=float))

    def _decode_le(self, raw: bytes) -> JointStateSample:
        sec, nanosec = _STAMP.unpack_from(raw, 4)
        # Offsets count from the start of the buffer; CDR alignment from the payload (+4).
        pos = _string_end(raw, 12)
        frame_id = raw[16:pos - 1].decode()
        pos += (-(pos - 4)) % 4
        names_start = pos
        cached = self._names_block
        if cached and raw.startswith(cached, names_start) and (names_start - 4) % 4 == 0:
            pos = names_start + len(cached)  # the same names as the previous message
        else:
            (count,) = _U32.unpack_from(raw, pos)
            pos += 4
            if pos + 5 * count > len(raw):  # each string takes 5 bytes at least
                raise ValueError("truncated JointState")
            for _ in range(count):
                pos += (-(pos - 4)) % 4
                pos = _string_end(raw, pos)
            block = raw[names_start:pos]
            self._names = self._decode_names(block, count)
            self._names_block = block
        end = len(raw)
        p, n, pos = _float64_sequence(raw, pos, end)
        v, nv, pos = _float64_sequence(raw, pos, end)
        e, ne, pos = _float64_sequence(raw, pos, end)
        _check_end(raw, pos)
        self.layout = (p, n), (v, nv), (e, ne)
        return JointStateSample(_Header(Stamp(sec, nanosec), frame_id), self._names, _float64s(raw, p, n),
                                _float64s(raw, v, nv), _float64s(raw, e, ne))

    def decode_block(self, raws: list) -> Optional[JointStateBlock]:
        """Decode many messages at once (numpy over the bytes laid side by side): those of the
        first message's length whose bytes outside the stamp and the arrays equal the first's.
        None when the first cannot be read this way (then decode them one by one)."""
        first = bytes(raws[0])
        if first[:2] != _LITTLE_ENDIAN_CDR:
            return None
        try:
            names = self._decode_le(first).name
        except (struct.error, ValueError, IndexError, UnicodeDecodeError):
            return None
        assert self.layout is not None  # set by the decoding of the first message just above
        (p, n), (v, nv), (e, ne) = self.layout
        size = len(first)
        rows = np.array([k for k, raw in enumerate(raws) if len(raw) == size], dtype=np.intp)
        data = np.frombuffer(b"".join([raws[k] for k in rows]), dtype=np.uint8).reshape(len(rows), size)
        same = np.ones(len(rows), dtype=bool)
        # Everything but the stamp (bytes 4 to 12) and the three arrays is the layout.
        for a, b in ((0, 4), (12, p), (p + 8 * n, v), (v + 8 * nv, e), (e + 8 * ne, size)):
            if b > a:
                same &= (data[:, a:b] == data[0, a:b]).all(axis=1)
        if not same.all():
            rows, data = rows[same], data[same]
        return JointStateBlock(rows, names, data[:, 4:8].copy().view("<i4")[:, 0],
                               data[:, 8:12].copy().view("<u4")[:, 0], data[:, p:p + 8 * n].copy().view("<f8"),
                               data[:, v:v + 8 * nv].copy().view("<f8"))

    @staticmethod
    def _decode_names(block: bytes, count: int) -> tuple:
        names, pos = [], 4
        for _ in range(count):
            pos += (-pos) % 4  # the block starts 4-aligned in the payload
            (length,) = _U32.unpack_from(block, pos)
            names.append(block[pos + 4:pos + 3 + length].decode())
            pos += 4 + length
        return tuple(names)


# ---------------------------------------------------------------------------- fixed-layout inputs
# Offsets count from the start of the buffer; CDR aligns from the payload (buffer offset 4).
def _doubles_after_header(raw: bytes, doubles: int, strings: int = 0) -> int:
    """Offset of the first of ``doubles`` float64 that end the message, after the header and
    ``strings`` more strings; every string and the message's size checked as rosbags does."""
    pos = _string_end(raw, 12)
    str(raw[16:pos - 1], "utf-8")  # rosbags refuses a frame_id that is not UTF-8 (raw: bytes or memoryview)
    for _ in range(strings):
        start = pos + (-(pos - 4)) % 4
        pos = _string_end(raw, start)
        str(raw[start + 4:pos - 1], "utf-8")
    pos += (-(pos - 4)) % 8
    end = pos + 8 * doubles
    if end > len(raw):
        raise ValueError("truncated message")
    _check_end(raw, end)
    return pos


def _wrench_force(raw: bytes, pos: int) -> tuple:
    return _D3.unpack_from(raw, pos)  # force; the torque (3 more) unread


def _imu_values(raw: bytes, pos: int) -> tuple:
    # orientation (4), orientation_covariance (9), angular_velocity (3), its covariance (9),
    # linear_acceleration (3), its covariance (9)
    return _D4.unpack_from(raw, pos), _D3.unpack_from(raw, pos + 13 * 8), _D1.unpack_from(raw, pos + 4 * 8)[0]


def _odometry_values(raw: bytes, pos: int) -> tuple:
    # pose: position (3), orientation (4), covariance (36); twist: linear (3), angular (3), covariance (36)
    return _D4.unpack_from(raw, pos + 3 * 8), _D6.unpack_from(raw, pos + 43 * 8)


def _bool_value(raw: bytes) -> bool:
    if len(raw) < 5:
        raise ValueError("truncated Bool")
    _check_end(raw, 5)
    return raw[4] != 0


def _bool_from_message(msg) -> bool:
    return bool(msg.data)


#: msgtype -> (float64 that end the message, strings after the header, its values from the offset of
#: the first of them, its values from a message object); None: no header (a Bool)
_VALUES = {
    "geometry_msgs/msg/WrenchStamped": (6, 0, _wrench_force, wrench_force),
    "sensor_msgs/msg/Imu": (37, 0, _imu_values, imu_values),
    "nav_msgs/msg/Odometry": (85, 1, _odometry_values, odometry_values),
    "std_msgs/msg/Bool": None,
}


class ValueDecoder:
    """The values the pipeline reads from one message type (``msgtype``, one of WrenchStamped, Imu,
    Odometry and Bool), straight from little-endian CDR. Other encodings and messages this cannot
    read go through ``rosbags`` (counted in ``fallbacks``), which raises for a corrupt message.

    A stream repeats its frame names: the bytes from the header's frame_id to the numbers (the
    strings and their padding) and the size of the last message read are kept, and a message with
    the same bytes there and the same size is read at the same offset without checking its strings
    again (they are the ones checked then)."""

    def __init__(self, typestore, msgtype: str):
        self._typestore, self._msgtype = typestore, msgtype
        layout = _VALUES[msgtype]
        self._from_message: Callable[[Any], Any] = _bool_from_message
        self._doubles, self._strings, self._values = 0, 0, None
        if layout is not None:
            self._doubles, self._strings, self._values, self._from_message = layout
        self._size = -1  # the last message's size (bytes) ...
        self._strings_block = b""  # ... its bytes 12 to the numbers ...
        self._pos = 0  # ... and the offset of its numbers
        self.fallbacks = 0

    def decode(self, raw):
        if raw[:2] == _LITTLE_ENDIAN_CDR:
            values = self._values
            try:
                if values is None:
                    return _bool_value(raw)
                pos = self._pos
                if len(raw) == self._size and raw[12:pos] == self._strings_block:
                    return values(raw, pos)  # the layout of the last message
                pos = _doubles_after_header(raw, self._doubles, self._strings)
                found = values(raw, pos)
                self._size, self._strings_block, self._pos = len(raw), bytes(raw[12:pos]), pos
                return found
            except (struct.error, ValueError):  # UnicodeDecodeError is a ValueError
                pass
        self.fallbacks += 1
        return self._from_message(self._typestore.deserialize_cdr(bytes(raw), self._msgtype))


__all__ = ["JointStateBlock", "JointStateDecoder", "JointStateSample", "Stamp", "ValueDecoder"]
