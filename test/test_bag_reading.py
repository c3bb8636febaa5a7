"""The bag's messages read a chunk at a time (bag/inputs.py ``mcap_chunks``): exactly what rosbags' own
reader yields, in its order, on plain, compressed, out-of-order and damaged bags, or None where rosbags
reads them (sqlite3, chunks overlapping in time)."""

from __future__ import annotations

import shutil
import struct

import pytest

pytest.importorskip("rosbags")

from rosbags.rosbag2 import Reader, StoragePlugin, Writer  # noqa: E402
from rosbags.rosbag2.enums import CompressionFormat, CompressionMode  # noqa: E402
from rosbags.rosbag2.storage_mcap import McapReader  # noqa: E402
from rosbags.typesys import Stores, get_typestore  # noqa: E402

from comanip_ros.bag.analysis import analyze_bag  # noqa: E402
from comanip_ros.bag.demo import TALOS_PARAMETERS, write_demo_bag  # noqa: E402
from comanip_ros.bag.inputs import mcap_chunks  # noqa: E402
from comanip_ros.pipeline import PipelineConfig  # noqa: E402

STORE = get_typestore(Stores.ROS2_JAZZY)


def _outcome(read):
    """``[(connection id, time in s from the bag's start, bytes), ...]`` and None, or what came before
    the error raised part-way and the error's type and text."""
    got = []
    try:
        for cid, t, raw in read():
            got.append((cid, t, bytes(raw)))
    except Exception as exc:  # noqa: BLE001 - the reader's own errors are what is compared
        return got, (type(exc).__name__, str(exc))
    return got, None


def _both(bag, topics=None):
    """What rosbags' reader and ``mcap_chunks`` each give for ``topics`` (all when None)."""
    with Reader(bag) as reader:
        t0 = reader.start_time
        connections = [c for c in reader.connections if topics is None or c.topic in topics]
        truth = _outcome(lambda: ((c.id, (t - t0) * 1e-9, raw) for c, t, raw in reader.messages(connections)))
        chunks = mcap_chunks(reader, connections)
        assert chunks is not None
        ours = _outcome(lambda: (m for found in chunks for m in found))
    return truth, ours


@pytest.fixture(scope="module")
def demo(tmp_path_factory):
    """A 3 s, 500 Hz demo bag (mcap, several chunks)."""
    return write_demo_bag(tmp_path_factory.mktemp("reading") / "demo", duration=3.0, rate=500.0)


def test_a_plain_bag_reads_as_rosbags_reads_it(demo):
    with Reader(demo) as reader:
        assert len(reader.storage.storages[0].chunks) > 2  # (the order across chunks is exercised)
    for topics in (None, {"/joint_states", "/left_ankle_ft", "/base_imu"}, {"/robot_description"}):
        truth, ours = _both(demo, topics)
        assert truth[1] is None and len(truth[0]) > 0
        assert ours == truth


def _write(path, messages, compression=None):
    """An mcap bag of ``(topic, log time ns, text)`` String messages, written in the order given
    (``compression``: rosbag2's mode, ``STORAGE``, ``FILE`` or ``MESSAGE``, zstd)."""
    writer = Writer(path, version=9, storage_plugin=StoragePlugin.MCAP)
    if compression is not None:
        writer.set_compression(CompressionMode[compression], CompressionFormat.ZSTD)
    with writer:
        connections = {}
        for topic, t, text in messages:
            if topic not in connections:
                connections[topic] = writer.add_connection(topic, "std_msgs/msg/String", typestore=STORE)
            msg = STORE.types["std_msgs/msg/String"](data=text)
            writer.write(connections[topic], t, STORE.serialize_cdr(msg, msg.__msgtype__))
    return path


def test_messages_out_of_time_order_in_a_chunk_are_sorted_as_rosbags_sorts_them(tmp_path):
    # one chunk, times going back and repeating (rosbags' sort is stable: ties keep the file's order)
    times = [50, 10, 30, 10, 20, 50, 0, 30]
    bag = _write(tmp_path / "unordered", [(f"/t{k % 2}", t, f"m{k}") for k, t in enumerate(times)])
    truth, ours = _both(bag)
    assert [round(t * 1e9) for _, t, _ in truth[0]] == sorted(times)
    assert ours == truth


@pytest.mark.parametrize("mode", ["STORAGE", "FILE"])
def test_a_compressed_bag_reads_as_rosbags_reads_it(tmp_path, mode):
    bag = _write(tmp_path / "zstd", [("/a" if k % 3 else "/b", 1000 * k, "x" * (k % 50)) for k in range(3000)],
                 compression=mode)
    truth, ours = _both(bag)
    assert truth[1] is None and len(truth[0]) == 3000 and ours == truth


def test_a_bag_of_compressed_messages_is_left_to_rosbags(tmp_path):
    bag = _write(tmp_path / "zstd", [("/a", 1000 * k, "x" * k) for k in range(30)], compression="MESSAGE")
    with Reader(bag) as reader:
        assert mcap_chunks(reader, list(reader.connections)) is None


def test_a_bag_of_two_files_reads_file_after_file_as_rosbags_reads_it(tmp_path):
    """rosbags reads a bag's files one after the other (not merged by time): the second file's times
    here start before the first's end, and its topics are a superset of the first's."""
    import yaml

    first = _write(tmp_path / "first", [("/a", 1000 * k, f"a{k}") for k in range(2000)])
    second = _write(tmp_path / "second", [("/b" if k % 2 else "/a", 500 * k + 7, f"b{k}") for k in range(3000)])
    both = tmp_path / "both"
    both.mkdir()
    shutil.copy(next(first.glob("*.mcap")), both / "both_0.mcap")
    shutil.copy(next(second.glob("*.mcap")), both / "both_1.mcap")
    metadata = yaml.safe_load((second / "metadata.yaml").read_text())
    info = metadata["rosbag2_bagfile_information"]
    info["relative_file_paths"] = ["both_0.mcap", "both_1.mcap"]
    info["files"] = []
    info["message_count"] = 5000
    for topic in info["topics_with_message_count"]:
        topic["message_count"] += 2000 if topic["topic_metadata"]["name"] == "/a" else 0
    (both / "metadata.yaml").write_text(yaml.safe_dump(metadata))
    truth, ours = _both(both)
    assert truth[1] is None and len(truth[0]) == 5000
    assert [t for _, t, _ in truth[0]] != sorted(t for _, t, _ in truth[0])  # file after file
    assert ours == truth
    truth, ours = _both(both, {"/b"})
    assert len(truth[0]) == 1500 and ours == truth


def test_chunks_overlapping_in_time_are_left_to_rosbags(tmp_path):
    # 400 kB messages: a chunk holds about two; the times go back and forth across the chunks
    big = "y" * 400_000
    bag = _write(tmp_path / "overlap", [("/big", t, big) for t in (10, 40, 20, 50, 30, 60)])
    with Reader(bag) as reader:
        assert len(reader.storage.storages[0].chunks) > 1
        assert mcap_chunks(reader, list(reader.connections)) is None


def test_a_sqlite3_bag_is_left_to_rosbags(tmp_path):
    bag = write_demo_bag(tmp_path / "db", duration=0.2, rate=100.0, storage="sqlite3")
    with Reader(bag) as reader:
        assert mcap_chunks(reader, list(reader.connections)) is None


def _first_chunk(data: bytes) -> int:
    pos = 8  # after the magic: records of opcode (1 byte), length (uint64 LE), content
    while data[pos] != 0x06:
        pos += 9 + struct.unpack_from("<Q", data, pos + 1)[0]
    return pos


def _damage(data: bytearray, chunk: int, how: str) -> None:
    records = chunk + 9 + 40  # the first record of the (uncompressed) chunk's data
    if how == "zeros":  # what test_bag.py's damaged copy does: a run of records zeroed
        data[chunk + 109:chunk + 4109] = bytes(4000)
    elif how == "long record":  # a message record's length past the chunk's end
        data[records + 1:records + 9] = struct.pack("<Q", 10 ** 9)
    elif how == "short record":  # a message record too short for its header
        pos = records
        while data[pos] != 0x05:
            pos += 9 + struct.unpack_from("<Q", data, pos + 1)[0]
        data[pos + 1:pos + 9] = struct.pack("<Q", 5)
    elif how == "length":  # the chunk's compressed size wrong
        data[chunk + 9 + 40 - 8:chunk + 9 + 40] = struct.pack("<Q", 12)
    elif how == "crc":  # a checksum that does not match (rosbags checks it when it is not zero)
        data[chunk + 9 + 24:chunk + 9 + 28] = struct.pack("<I", 12345)
    elif how == "bytes":  # bytes flipped in the middle of a chunk
        for k in range(chunk + 3000, chunk + 60_000, 997):
            data[k] ^= 0xA5


@pytest.mark.parametrize("how", ["zeros", "long record", "short record", "length", "crc", "bytes"])
def test_a_damaged_chunk_reads_or_fails_as_rosbags_does(demo, tmp_path, how):
    """Where a chunk does not parse cleanly rosbags' reading of it decides: the same messages, or the
    same error after the same messages."""
    damaged = tmp_path / "damaged"
    shutil.copytree(demo, damaged)
    mcap = next(damaged.glob("*.mcap"))
    data = bytearray(mcap.read_bytes())
    _damage(data, _first_chunk(data), how)
    mcap.write_bytes(bytes(data))
    truth, ours = _both(damaged, {"/joint_states", "/left_ankle_ft", "/right_ankle_ft", "/base_imu"})
    assert ours == truth


def test_analyze_reads_an_mcap_bag_without_rosbags_message_iterator(demo, tmp_path, monkeypatch):
    """The speed of issue 29: the analysis reads the chunks itself. Its CSV is the same as when rosbags
    reads the bag."""
    from comanip_ros.bag import inputs

    config = PipelineConfig.from_parameters(dict(TALOS_PARAMETERS))
    with monkeypatch.context() as patched:
        patched.setattr(inputs, "mcap_chunks", lambda reader, connections: None)  # rosbags reads it
        reference = analyze_bag(demo, config, tmp_path / "reference", figure=False)
    expected = (tmp_path / "reference" / "comanip.csv").read_bytes()

    def refused(*args, **kwargs):
        raise AssertionError("rosbags' message iterator used")

    monkeypatch.setattr(McapReader, "messages", refused)
    summary = analyze_bag(demo, config, tmp_path / "fast", figure=False)
    assert (tmp_path / "fast" / "comanip.csv").read_bytes() == expected
    assert summary.samples_read == reference.samples_read == 1501 and not summary.partial
