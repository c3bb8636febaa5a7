"""The fast CDR readers of the bag tools (comanip_ros.conversion.cdr, the bag tools and the node) against rosbags' own deserialiser on
byte-mutated messages: whatever rosbags refuses, they refuse; whatever both read, they read alike."""

import numpy as np
import pytest

from comanip_ros.conversion.cdr import JointStateDecoder, ValueDecoder
from comanip_ros.conversion.messages import imu_values, odometry_values, wrench_force
from messages import TYPESTORE, boolean, imu, joint_state, odometry, serialize, wrench


def _mutations(raw: bytes, rng: np.random.Generator, count: int):
    """``count`` mutated copies of ``raw``: a byte set to a random value, a bit flipped, a byte set
    to zero, a truncation, bytes appended, a byte inserted or deleted, a length field changed."""
    raw = bytes(raw)
    n = len(raw)
    for k in range(count):
        data = bytearray(raw)
        kind = k % 8
        i = int(rng.integers(0, n))
        if kind == 0:
            data[i] = int(rng.integers(0, 256))
        elif kind == 1:
            data[i] ^= 1 << int(rng.integers(0, 8))
        elif kind == 2:
            data[i] = 0
        elif kind == 3:
            del data[i:]
        elif kind == 4:
            data += bytes(rng.integers(0, 256, int(rng.integers(1, 9)), dtype=np.uint8))
        elif kind == 5:
            data.insert(i, int(rng.integers(0, 256)))
        elif kind == 6:
            del data[i]
        else:  # a little-endian uint32 at a 4-aligned offset (every length field is one) nudged
            j = 4 + 4 * int(rng.integers(0, max((n - 8) // 4, 1)))
            value = int.from_bytes(data[j:j + 4], "little")
            value = max(value + int(rng.choice([-2, -1, 1, 2, 1000])), 0) % 2**32
            data[j:j + 4] = value.to_bytes(4, "little")
        yield bytes(data)


def _compare(reference, fast, mutated: list) -> list:
    """The mutated messages on which ``fast`` and ``reference`` disagree (refusal or value)."""
    disagreements = []
    for data in mutated:
        try:
            expected = reference(data)
        except Exception:  # noqa: BLE001 - rosbags refuses it
            expected = None
        try:
            got = fast(data)
        except Exception:  # noqa: BLE001 - the fast reader (with its rosbags fallback) refuses it
            got = None
        if got != expected:
            disagreements.append((data, expected is None, got is None))
    return disagreements


def _joint_state_fields(sample) -> tuple:
    return (sample.header.stamp.sec, sample.header.stamp.nanosec, sample.header.frame_id, tuple(sample.name),
            *(np.asarray(a, dtype="<f8").tobytes() for a in (sample.position, sample.velocity, sample.effort)))


JOINT_STATES = [
    joint_state(["a"], [1.0]),
    joint_state(["leg_left_1_joint", "leg_left_2_joint", "torso_1_joint"], [0.1, -0.2, 0.3], [1.0, 2.0, 3.0], t=5.5),
    joint_state(["ab", "cde", "f"], [1.0, 2.0, 3.0], None, t=1.25, efforts=[4.0, 5.0, 6.0]),
    joint_state([], []),
]


@pytest.mark.parametrize("frame", ["", "b", "base", "base_link_xyz"])
def test_joint_state_decoder_refuses_what_rosbags_refuses(frame):
    rng = np.random.default_rng(19)
    mutated = []
    for msg in JOINT_STATES:
        msg.header.frame_id = frame
        mutated += list(_mutations(serialize(msg), rng, 1200))

    def reference(data):
        return _joint_state_fields(TYPESTORE.deserialize_cdr(data, "sensor_msgs/msg/JointState"))

    fresh = JointStateDecoder(TYPESTORE)  # names cached from the previous message: exercised too
    bad = _compare(reference, lambda data: _joint_state_fields(fresh.decode(data)), mutated)
    assert not bad, f"{len(bad)} of {len(mutated)} mutated JointStates read differently, e.g. {bad[:3]}"
    # And in blocks: what decode_block reads equals the message-by-message reading.
    decoder = JointStateDecoder(TYPESTORE)
    for start in range(0, len(mutated), 64):
        raws = mutated[start:start + 64]
        block = decoder.decode_block(raws)
        if block is None or not len(block.rows):
            continue
        for row, k in enumerate(block.rows):
            sample = JointStateDecoder(TYPESTORE).decode(raws[k])
            assert block.names == sample.name
            assert (int(block.sec[row]), int(block.nanosec[row])) == (sample.header.stamp.sec,
                                                                      sample.header.stamp.nanosec)
            assert block.position[row].tobytes() == sample.position.tobytes()
            assert block.velocity[row].tobytes() == np.asarray(sample.velocity, dtype="<f8").tobytes()


def test_value_decoders_refuse_what_rosbags_refuses():
    rng = np.random.default_rng(20)
    readers = {"geometry_msgs/msg/WrenchStamped": wrench_force, "sensor_msgs/msg/Imu": imu_values,
               "nav_msgs/msg/Odometry": odometry_values, "std_msgs/msg/Bool": lambda m: bool(m.data)}
    for frame in ("", "l", "left_ankle", "left_sole_link"):
        o = odometry((0.0, 0.0, 0.1, 1.0), (1, 2, 3, 4, 5, 6))
        o.header.frame_id, o.child_frame_id = frame, frame[::-1] + "x"
        i = imu((0.1, 0.0, 0.0, 1.0), (0.5, 0.25, 0.125))
        i.header.frame_id = frame
        for msg in (wrench(123.0, t=2.5, frame=frame, fx=4.0), i, o, boolean(True)):
            msgtype = msg.__msgtype__
            read = readers[msgtype]
            mutated = list(_mutations(serialize(msg), rng, 600))
            decoder = ValueDecoder(TYPESTORE, msgtype)

            def reference(data, read=read, msgtype=msgtype):
                return read(TYPESTORE.deserialize_cdr(data, msgtype))

            bad = _compare(reference, decoder.decode, mutated)
            assert not bad, f"{msgtype}: {len(bad)} of {len(mutated)} mutated messages read differently, e.g. {bad[:3]}"


def test_missing_string_terminator_is_refused():
    """The case the issue found: a JointState whose frame_id or joint name lost its terminating
    zero byte is not a message rosbags reads, so the fast reader must not read it either."""
    raw = bytearray(serialize(joint_state(["a", "b"], [1.0, 2.0])))
    # frame_id "": its length 1 at offset 12, its terminator at 16; two names from 20, "a" ending at 29.
    assert raw[12:17] == b"\x01\x00\x00\x00\x00" and raw[20:30] == b"\x02\x00\x00\x00\x02\x00\x00\x00a\x00"
    for offset in (16, 29):
        broken = bytearray(raw)
        broken[offset] = ord("x")
        with pytest.raises(Exception):
            TYPESTORE.deserialize_cdr(bytes(broken), "sensor_msgs/msg/JointState")
        with pytest.raises(Exception):
            JointStateDecoder(TYPESTORE).decode(bytes(broken))


def test_a_value_decoder_checks_a_streams_strings_once_and_again_when_they_change(monkeypatch):
    """A stream repeats its header's strings: they are checked (and the numbers' offset found) for
    the first message, the next ones of the same size and strings read at that offset; another
    frame_id of the same length is checked again. Every value is rosbags' own."""
    from comanip_ros.conversion import cdr

    checked = []
    layout = cdr._doubles_after_header
    monkeypatch.setattr(cdr, "_doubles_after_header", lambda *args: checked.append(args[1:]) or layout(*args))
    decoder = ValueDecoder(TYPESTORE, "geometry_msgs/msg/WrenchStamped")
    raws = [serialize(wrench(100.0 + k, t=0.001 * k, frame="left_sole_link", fx=-0.5 * k)) for k in range(200)]
    assert [decoder.decode(raw) for raw in raws] == [
        wrench_force(TYPESTORE.deserialize_cdr(raw, "geometry_msgs/msg/WrenchStamped")) for raw in raws]
    assert len(checked) == 1
    other = serialize(wrench(7.0, frame="right_sole_link"))  # (as long as "left_sole_link")
    assert decoder.decode(other) == (0.0, 0.0, 7.0) and len(checked) == 2
    assert decoder.decode(memoryview(raws[5])) == (-2.5, 0.0, 105.0) and len(checked) == 3  # the layout changed
    assert decoder.decode(memoryview(raws[6])) == (-3.0, 0.0, 106.0) and len(checked) == 3  # a memoryview too


def test_value_decoders_that_read_a_valid_message_just_before_refuse_what_rosbags_refuses():
    """The same mutations as above, each read just after the message it mutates, by one decoder:
    its layout kept from the valid message never lets a mutated one through."""
    rng = np.random.default_rng(21)
    readers = {"geometry_msgs/msg/WrenchStamped": wrench_force, "sensor_msgs/msg/Imu": imu_values,
               "nav_msgs/msg/Odometry": odometry_values, "std_msgs/msg/Bool": lambda m: bool(m.data)}
    o = odometry((0.0, 0.0, 0.1, 1.0), (1, 2, 3, 4, 5, 6))
    o.header.frame_id, o.child_frame_id = "odom", "base_link"
    for msg in (wrench(123.0, t=2.5, frame="left_sole_link", fx=4.0), imu((0.1, 0.0, 0.0, 1.0), (0.5, 0.25, 0.125)),
                o, boolean(True)):
        msgtype, valid = msg.__msgtype__, serialize(msg)
        read = readers[msgtype]
        decoder = ValueDecoder(TYPESTORE, msgtype)

        def after_valid(data, decoder=decoder, valid=valid, read=read, msgtype=msgtype):
            assert decoder.decode(valid) == read(TYPESTORE.deserialize_cdr(valid, msgtype))
            return decoder.decode(data)

        def reference(data, read=read, msgtype=msgtype):
            return read(TYPESTORE.deserialize_cdr(data, msgtype))

        mutated = list(_mutations(valid, rng, 800))
        bad = _compare(reference, after_valid, mutated)
        assert not bad, f"{msgtype}: {len(bad)} of {len(mutated)} mutated messages read differently, e.g. {bad[:3]}"
