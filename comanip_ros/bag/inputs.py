"""A bag read into time-ordered inputs: the first step of ``comanip analyze``.

The bag is read with ``rosbags`` (both storage formats: mcap, the Jazzy default, and sqlite3).
:func:`open_bag` opens it; :class:`BagInputs` finds the configured topics in it and the role of each
(joint states, a contact, odometry, IMU, the robot description), checking every connection's type,
and yields their messages in log-time order with their time (s from the bag's start), checking each
as it comes (a corrupt or truncated bag, a timestamp that is not one). The replay (replay.py) takes
them through the pipeline; at the end :meth:`BagInputs.account` compares the messages read with the
bag's metadata.
"""

from __future__ import annotations

import sys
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


class BagInputs:
    """The messages of the configured topics of an open bag (``reader``), in log-time order.

    ``roles``: :func:`topic_roles`; ``connections``: the bag's connections of those topics. After
    :meth:`messages`, ``count`` is the number read and ``counts`` the number per connection id."""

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

    def messages(self, bar=None) -> Iterator[tuple]:
        """``(connection id, time in s from the bag's start, raw CDR bytes)`` of each message, in
        log-time order; ``bar`` (:meth:`progress`) is advanced as they come. :raises BagError:."""
        t0 = self.reader.start_time
        counts = self.counts
        count = 0
        messages = self.reader.messages(connections=self.connections)
        while True:
            try:
                connection, timestamp, raw = next(messages)
            except StopIteration:
                break
            except Exception as exc:  # noqa: BLE001 - rosbags and its storage raise many kinds
                raise BagError(f"bag '{self.bag}' is corrupt or truncated after {count} messages: "
                               f"{type(exc).__name__}: {one_line(exc, Path(self.bag))}") from exc
            count += 1
            if type(timestamp) is not int:  # an sqlite3 database can hold any value there
                raise BagError(f"bag '{self.bag}' is corrupt: message {count} (on '{connection.topic}') has the "
                               f"timestamp {str(timestamp)[:40]!r}, not a whole number of nanoseconds")
            cid = connection.id
            counts[cid] += 1
            yield cid, (timestamp - t0) * 1e-9, raw
            if bar is not None and not count % 500:
                bar.update(500)
        self.count = count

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


__all__ = ["BagInputs", "EXPECTED_TYPES", "JOINT_STATE", "one_line", "open_bag", "topic_roles", "typestore"]
