"""A bag read into time-ordered inputs: the first step of ``comanip analyze``.

The bag is read with ``rosbags`` (both storage formats: mcap, the Jazzy default, and sqlite3).
:func:`open_bag` opens it; :class:`BagInputs` finds the configured topics in it and the role of each
(joint states, a contact, odometry, IMU, the robot description), checking every connection's type,
and yields their messages in log-time order with their time (s from the bag's start), checking each
as it comes (a corrupt or truncated bag, a timestamp that is not one). The replay (replay.py) takes
them through the pipeline; at the end :meth:`BagInputs.account` compares the messages read with the
bag's metadata.

An mcap bag's chunks are read here (:func:`mcap_chunks`), not through rosbags' message iterator,
which builds a few Python objects per record and merges the chunks through a heap: about three
times as long per message. The same records in the same order, or rosbags' own reading wherever
anything differs from a plain bag (a chunk that does not parse cleanly is read by rosbags, so a
damaged one raises or is cut short as it would there).
"""

from __future__ import annotations

import struct
import sys
from collections import Counter
from operator import itemgetter
from pathlib import Path
from typing import TYPE_CHECKING, Iterator, Optional

from ..exceptions import BagError
from ..pipeline import PipelineConfig

if TYPE_CHECKING:
    from .summary import AnalysisSummary

JOINT_STATE = "sensor_msgs/msg/JointState"
EXPECTED_TYPES = {"bool": "std_msgs/msg/Bool", "wrench": "geometry_msgs/msg/WrenchStamped"}


def typestore():
    """ROS 2 Jazzy's types: every topic the analysis reads is of a common_interfaces type, and
    :class:`BagInputs` checks each one's type by name."""
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_JAZZY)


def open_bag(reader_class, bag: Path):
    """The bag at ``bag`` opened with ``reader_class`` (rosbags' Reader). :raises BagError:."""
    try:
        reader = reader_class(bag)
        reader.open()
    except Exception as exc:  # noqa: BLE001 - rosbags raises several kinds for unreadable bags
        raise BagError(f"cannot open bag '{bag}': {one_line(exc, bag)}") from exc
    return reader


def one_line(exc: BaseException, bag: Path) -> str:
    """The reason of an error as one line; a YAML error in the bag's metadata as its file,
    line, column and problem."""
    seen: set[int] = set()
    e: Optional[BaseException] = exc
    while e is not None and id(e) not in seen:
        seen.add(id(e))
        mark, problem = getattr(e, "problem_mark", None), getattr(e, "problem", None)
        if mark is not None and problem:
            where = bag / "metadata.yaml" if bag.is_dir() else bag
            return f"{where} line {mark.line + 1}, column {mark.column + 1}: {problem}"
        e = e.__cause__ or e.__context__
    return " ".join(str(exc).split())


def _absolute(topic: str) -> str:
    """A relative topic name as the node resolves it in the root namespace (bags store absolute ones)."""
    return topic if topic.startswith("/") else "/" + topic


def topic_roles(reader, config: PipelineConfig, need_description: bool, summary: AnalysisSummary) -> dict:
    """topic -> [(role, argument), ...] (a topic can feed several contacts, as the node's one
    subscription per contact does), checking presence and the type of every connection of every
    configured topic. :raises BagError:."""
    present: dict = {}
    for c in reader.connections:
        present.setdefault(c.topic, []).append(c.msgtype)
    roles: dict = {}

    def want(topic, msgtype, role, arg=None, required=True):
        topic = _absolute(topic)
        if topic not in present:
            if required:
                raise BagError(f"topic '{topic}' ({msgtype}) is not in the bag; it has: "
                               f"{', '.join(sorted(present)) or 'no topics'}")
            return
        wrong = sorted(set(present[topic]) - {msgtype})
        if wrong:
            types = " and ".join(sorted(set(present[topic])))
            several = f" ({len(present[topic])} connections: {types})" if len(present[topic]) > 1 else ""
            raise BagError(f"topic '{topic}' has type {', '.join(wrong)}{several}, expected {msgtype}")
        if (role, arg) not in roles.setdefault(topic, []):
            roles[topic].append((role, arg))

    topics = list(dict.fromkeys(map(_absolute, config.joint_states_topics)))  # one sample per message
    found = [t for t in topics if t in present]
    if not found:
        raise BagError(f"none of the joint_states topics {list(config.joint_states_topics)} is in the bag; "
                       f"it has: {', '.join(sorted(present)) or 'no topics'}")
    for topic in topics:
        if topic not in present:
            summary.warn(f"joint_states topic '{topic}' is not in the bag: its joints get no state from it")
    for topic in found:
        want(topic, JOINT_STATE, "joints")
    for c in config.contacts:
        if c.source != "always":
            want(c.topic, EXPECTED_TYPES[c.source], "contact", c.frame)
    if config.odometry_topic:
        want(config.odometry_topic, "nav_msgs/msg/Odometry", "odometry")
    if config.imu_topic:
        want(config.imu_topic, "sensor_msgs/msg/Imu", "imu")
    if config.robot_description_topic:
        want(config.robot_description_topic, "std_msgs/msg/String", "description", required=need_description)
    if need_description and _absolute(config.robot_description_topic or "?") not in roles:
        raise BagError("no robot model: set urdf_path or robot_description, or record "
                       f"{config.robot_description_topic or 'the robot_description topic'} in the bag")
    return roles


_RECORD = struct.Struct("<BQ")  # an mcap record's opcode and length ...
_RECORD_HEADER = 9  # ... their bytes
#: Bytes from a Chunk record's start to its CRC (after the header and its two times and uncompressed size),
#: and to its compression's name (after the CRC and the name's length; the compressed size follows the name).
_CHUNK_CRC = 33
_CHUNK_COMPRESSION = 41
_COMPRESSED_SIZE = 8
#: a Message record's opcode, length, channel id, sequence and log time (its publish time unread)
_MESSAGE_RECORD = struct.Struct("<BQHIQ")
_MESSAGE_HEADER = 22  # channel id, sequence, log time, publish time: the bytes before the data


def mcap_chunks(reader, connections: list) -> Optional[Iterator[list[tuple]]]:
    """The messages of ``connections`` of an open rosbags ``reader`` of mcap storage, a chunk at a time:
    lists of ``(connection id, log time in s from the bag's start, raw CDR bytes)``, of what
    ``reader.messages(connections)`` yields, in its order. None when the bag is not read this way (sqlite3,
    per-message compression, no chunk index, chunks whose times overlap, a rosbags without these
    internals): then read it with rosbags."""
    if not connections:  # (rosbags reads every connection then)
        return None
    try:
        from rosbags.rosbag2.reader import DirectoryReader
        from rosbags.rosbag2.storage_mcap import McapReader, decompress, msgsrc, read_exact

        storage = reader.storage
        if isinstance(storage, McapReader):
            plans = [(storage, {c.id: c for c in connections})]
        elif isinstance(storage, DirectoryReader) and storage.metadata.compression_mode != "message":
            plans = [(part, _connection_map(part, connections)) for part in storage.storages]
        else:
            return None
        sources = []
        for part, channels in plans:
            if not isinstance(part, McapReader) or not part.chunks or part.bio is None:
                return None
            infos = sorted((c for c in part.chunks if any(c.channel_count.get(cid, 0) for cid in channels)),
                           key=lambda c: c.message_start_time)
            # rosbags merges the chunks by time: in sequence when none starts before the last one's end
            if any(b.message_start_time <= a.message_end_time for a, b in zip(infos, infos[1:])):
                return None
            sources.append((part.bio, infos, channels))
        t0 = reader.start_time
    except (ImportError, AttributeError, TypeError):
        return None

    def chunk(bio, info, channels: dict) -> list[tuple]:
        try:
            return _chunk_messages(bio, info, {k: c.id for k, c in channels.items()}, t0, decompress, read_exact)
        except Exception:  # noqa: BLE001 - anything irregular: rosbags' reading decides (raises, or cuts short)
            return [(m.connection.id, (m.timestamp - t0) * 1e-9, m.data)
                    for m in msgsrc(info, channels, info.message_start_time, info.message_end_time + 1, bio)
                    if m.offset]

    def each() -> Iterator[list[tuple]]:
        for bio, infos, channels in sources:
            for info in infos:
                yield chunk(bio, info, channels)

    return each()


def _connection_map(storage, connections: list) -> dict:
    """storage connection id -> the reader's connection, as rosbags' DirectoryReader.messages matches them."""
    found = {}
    for x in storage.connections:
        for y in connections:
            if (y.topic == x.topic and y.msgtype == x.msgtype and y.ext == x.ext
                    and (not x.digest or not y.digest or y.digest == x.digest)):
                found[x.id] = y
                break
    return found


def _chunk_messages(bio, info, channels: dict, t0: int, decompress, read_exact) -> list[tuple]:
    """One chunk's ``(connection id, log time in s from t0 (ns), bytes)`` of ``channels`` (storage id ->
    connection id) in log-time order, read as rosbags' ``msgsrc`` reads them (records of the chunk's time
    range only); :raises ValueError: (or ``struct.error``) where its reading would differ."""
    bio.seek(info.chunk_start_offset + _CHUNK_CRC)
    (crc,) = struct.unpack("<I", read_exact(bio, 4))
    bio.seek(info.chunk_start_offset + _CHUNK_COMPRESSION + len(info.compression) + _COMPRESSED_SIZE)
    data = decompress(read_exact(bio, info.compressed_size), info.compression, info.uncompressed_size, crc)
    start, stop = info.message_start_time, info.message_end_time + 1
    head, record = _MESSAGE_RECORD.unpack_from, _RECORD.unpack_from
    found: list[tuple] = []
    times: list[int] = []  # (the order: the times in s may tie where the ns do not)
    append, keep = found.append, times.append
    pos, end, ordered, last = 0, len(data), True, -1
    while pos < end:
        try:  # a message record's header and the channel and time after it, in one call
            op, size, channel, _, t = head(data, pos)
        except struct.error:  # a record shorter than that at the chunk's end
            op, size = record(data, pos)
        body = pos + _RECORD_HEADER
        pos = body + size
        if op == 0x05:
            if size < _MESSAGE_HEADER or pos > end:
                raise ValueError("irregular message record")
            cid = channels.get(channel)
            if cid is not None and start <= t < stop:
                append((cid, (t - t0) * 1e-9, data[body + _MESSAGE_HEADER:pos]))
                keep(t)
                if t < last:
                    ordered = False
                last = t
    if not ordered:  # rosbags sorts a chunk's messages by time (a stable sort)
        found = [found[k] for k in sorted(range(len(times)), key=times.__getitem__)]
    return found


class BagInputs:
    """The messages of the configured topics of an open bag (``reader``), in log-time order.

    ``roles``: :func:`topic_roles`; ``connections``: the bag's connections of those topics. After
    :meth:`batches`, ``count`` is the number read and ``counts`` the number per connection id."""

    def __init__(self, reader, config: PipelineConfig, need_description: bool, summary: AnalysisSummary):
        self.reader, self.bag = reader, summary.bag
        self.roles = topic_roles(reader, config, need_description, summary)
        self.connections = [c for c in reader.connections if c.topic in self.roles]
        self.counts = {c.id: 0 for c in self.connections}
        self.count = 0

    def progress(self, enabled: bool):
        """A progress bar on stderr for the messages to read (tqdm), or None."""
        if not enabled:
            return None
        try:
            from tqdm import tqdm
        except ImportError:
            return None
        total = sum(c.msgcount for c in self.connections)
        return tqdm(total=total, unit="msg", file=sys.stderr, desc="analyzing", mininterval=0.5)

    def batches(self, bar=None) -> Iterator[list[tuple]]:
        """``(connection id, time in s from the bag's start, raw CDR bytes)`` of each message, in
        log-time order, in lists (an mcap chunk's, or up to 1,000); ``bar`` (:meth:`progress`) is
        advanced as they come. :raises BagError: after the messages read before the fault are given."""
        t0, counts, count = self.reader.start_time, self.counts, 0
        chunks = mcap_chunks(self.reader, self.connections)
        if chunks is not None:
            while True:
                try:
                    chunk = next(chunks)
                except StopIteration:
                    break
                except Exception as exc:  # noqa: BLE001 - rosbags and its storage raise many kinds
                    raise self._corrupt(count, exc) from exc
                for cid, n in Counter(map(itemgetter(0), chunk)).items():
                    counts[cid] += n
                count += len(chunk)
                yield chunk
                if bar is not None:
                    bar.update(len(chunk))
            self.count = count
            return
        messages = self.reader.messages(connections=self.connections)
        batch: list = []
        while True:
            try:
                connection, timestamp, raw = next(messages)
            except StopIteration:
                break
            except Exception as exc:  # noqa: BLE001 - rosbags and its storage raise many kinds
                if batch:  # what came before the fault is taken first
                    yield batch
                raise self._corrupt(count, exc) from exc
            count += 1
            if type(timestamp) is not int:  # an sqlite3 database can hold any value there
                if batch:
                    yield batch
                raise BagError(f"bag '{self.bag}' is corrupt: message {count} (on '{connection.topic}') has the "
                               f"timestamp {str(timestamp)[:40]!r}, not a whole number of nanoseconds")
            cid = connection.id
            counts[cid] += 1
            batch.append((cid, (timestamp - t0) * 1e-9, raw))
            if len(batch) == 1000:
                yield batch
                batch = []
                if bar is not None:
                    bar.update(1000)
        if batch:
            yield batch
        self.count = count

    def _corrupt(self, count: int, exc: BaseException) -> BagError:
        return BagError(f"bag '{self.bag}' is corrupt or truncated after {count} messages: "
                        f"{type(exc).__name__}: {one_line(exc, Path(self.bag))}")

    @property
    def duration(self) -> float:
        """The bag's duration in s (0 when no message was read)."""
        return (self.reader.end_time - self.reader.start_time) * 1e-9 if self.count else 0.0

    def account(self, summary: AnalysisSummary) -> None:
        """The messages read and the metadata's counts per topic into ``summary`` (fewer read:
        :attr:`AnalysisSummary.partial`), with a warning for each connection whose count is not the
        bag's metadata's."""
        for c in self.connections:
            summary.messages[c.topic] += self.counts[c.id]
            summary.expected[c.topic] += c.msgcount
            if any(role == "joints" for role, _ in self.roles[c.topic]):
                summary.samples_expected += c.msgcount
            if c.msgcount != self.counts[c.id]:
                cause = ("the bag may be corrupt or truncated (its reader stops quietly at a damaged chunk), or its "
                         "metadata wrong" if self.counts[c.id] < c.msgcount else "its metadata is wrong")
                summary.warn(f"topic '{c.topic}' ({c.msgtype}): the bag's metadata counts {c.msgcount} messages, "
                             f"{self.counts[c.id]} could be read: {cause}")


__all__ = ["BagInputs", "EXPECTED_TYPES", "JOINT_STATE", "mcap_chunks", "one_line", "open_bag", "topic_roles",
           "typestore"]
