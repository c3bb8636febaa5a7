"""Fast reading of ``sensor_msgs/msg/JointState`` from CDR bytes, for 1 kHz bags.

``rosbags``' generic deserialiser costs about 24 us for a 32-joint JointState, a third of an
evaluation (small fixed messages such as WrenchStamped cost it about 4 us: they stay with it).
This decoder reads the little-endian CDR layout directly: header (stamp,
frame_id), ``name`` (string sequence), ``position``, ``velocity``, ``effort`` (float64 sequences,
8-byte aligned from the start of the payload). A bag repeats the same name list in every
message, so the name block is compared as bytes with the previous message's and decoded only when
it changes. Anything else (big-endian data, a truncated or inconsistent message) falls back to
``rosbags``, which raises its own error for a corrupt message. Tests compare both on real bags.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

import numpy as np

_U32 = struct.Struct("<I")
_STAMP = struct.Struct("<iI")
_LITTLE_ENDIAN_CDR = (b"\x00\x01", b"\x00\x03")  # CDR_LE, PL_CDR_LE


@dataclass(frozen=True)
class Stamp:
    sec: int
    nanosec: int


@dataclass(frozen=True)
class _Header:
    stamp: Stamp
    frame_id: str


@dataclass(frozen=True)
class JointStateSample:
    """The fields of a JointState the pipeline reads (same attribute names as the message)."""

    header: _Header
    name: tuple
    position: np.ndarray
    velocity: np.ndarray
    effort: np.ndarray


class JointStateDecoder:
    def __init__(self, typestore, msgtype: str = "sensor_msgs/msg/JointState"):
        self._typestore = typestore
        self._msgtype = msgtype
        self._names_block = b""
        self._names: tuple = ()
        self.fallbacks = 0

    def decode(self, raw) -> JointStateSample:
        raw = bytes(raw)
        if raw[:2] in _LITTLE_ENDIAN_CDR:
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
        pos = 12  # offsets count from the start of the buffer; CDR alignment from the payload (+4)
        (length,) = _U32.unpack_from(raw, pos)
        frame_id = raw[pos + 4:pos + 3 + length].decode() if length else ""
        pos += 4 + length
        pos += (-(pos - 4)) % 4
        names_start = pos
        cached = self._names_block
        if cached and raw.startswith(cached, names_start) and (names_start - 4) % 4 == 0:
            pos = names_start + len(cached)  # the same names as the previous message
        else:
            (count,) = _U32.unpack_from(raw, pos)
            pos += 4
            for _ in range(count):
                pos += (-(pos - 4)) % 4
                (length,) = _U32.unpack_from(raw, pos)
                pos += 4 + length
            if pos > len(raw):
                raise ValueError("truncated JointState")
            block = raw[names_start:pos]
            self._names = self._decode_names(block, count)
            self._names_block = block
        names = self._names
        arrays = []
        for _ in range(3):  # position, velocity, effort
            pos += (-(pos - 4)) % 4
            (n,) = _U32.unpack_from(raw, pos)
            pos += 4
            if n:
                pos += (-(pos - 4)) % 8
                end = pos + 8 * n
                if end > len(raw):
                    raise ValueError("truncated JointState")
                arrays.append(np.frombuffer(raw, dtype="<f8", count=n, offset=pos))
                pos = end
            else:
                arrays.append(np.empty(0))
        if pos > len(raw):
            raise ValueError("truncated JointState")
        return JointStateSample(_Header(Stamp(sec, nanosec), frame_id), names, *arrays)

    @staticmethod
    def _decode_names(block: bytes, count: int) -> tuple:
        names, pos = [], 4
        for _ in range(count):
            pos += (-pos) % 4  # the block starts 4-aligned in the payload
            (length,) = _U32.unpack_from(block, pos)
            names.append(block[pos + 4:pos + 3 + length].decode())
            pos += 4 + length
        return tuple(names)

