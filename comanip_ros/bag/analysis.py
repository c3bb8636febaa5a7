"""``comanip analyze``: replay a rosbag2 recording through the pipeline, sample by sample.

The bag is read with ``rosbags`` (both storage formats: mcap, the Jazzy default, and sqlite3). Every
message of the configured topics goes to the same :class:`~comanip_ros.pipeline.BalancePipeline`
the node uses, in log-time order, with ``now`` = the message's log time: each joint_states sample is
evaluated with the contact and base state in force at that time. Every joint_states sample becomes
one CSV row, evaluated (``status = ok``) or not (``status`` = the reason), so the summary accounts for
all of them. The pipeline's ``max_rate`` does not apply: every sample is evaluated.
"""

from __future__ import annotations

import concurrent.futures
import csv
import logging
import math
import multiprocessing
import statistics
import sys
from collections import Counter
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Optional

import numpy as np

from ..conversion.messages import MessageTypes
from ..conversion.outputs import output_frame
from ..exceptions import ComanipError
from ..pipeline import BalancePipeline, PipelineConfig
from .cdr import JointStateDecoder, ValueDecoder

LOG = logging.getLogger(__name__)

JOINT_STATE = "sensor_msgs/msg/JointState"
EXPECTED_TYPES = {"bool": "std_msgs/msg/Bool", "wrench": "geometry_msgs/msg/WrenchStamped"}
CSV_COLUMNS = ("t", "stamp", "status", "contacts", "r1", "r2", "r3", "axes_qx", "axes_qy", "axes_qz", "axes_qw",
               "center_x", "center_y", "center_z", "horizontal_area", "volume", "base_orientation")
_NUMBERS = ",".join(["%.9g"] * 12)


class BagError(ComanipError):
    """The bag cannot be analysed: unreadable, corrupt, missing topic, unexpected type ..."""


@dataclass
class AnalysisSummary:
    bag: str
    samples_read: int = 0
    evaluated: int = 0
    skipped: Counter = field(default_factory=Counter)
    duration: float = 0.0
    area: dict = field(default_factory=dict)  # min, median, max
    time_below: dict = field(default_factory=dict)  # threshold name -> seconds
    thresholds: dict = field(default_factory=dict)
    messages: Counter = field(default_factory=Counter)  # per topic
    csv: Optional[Path] = None
    figure: Optional[Path] = None
    output_bag: Optional[Path] = None
    decoder_fallbacks: int = 0

    def format(self) -> str:
        lines = [f"bag: {self.bag}", f"duration: {self.duration:.2f} s",
                 f"joint_states samples: {self.samples_read} read, {self.evaluated} evaluated, "
                 f"{sum(self.skipped.values())} skipped"]
        for reason, n in sorted(self.skipped.items()):
            lines.append(f"  skipped ({reason}): {n}")
        if self.area:
            lines.append(f"horizontal area (m/s^2)^2: min {self.area['min']:.1f}, median {self.area['median']:.1f}, "
                         f"max {self.area['max']:.1f}")
        for name, seconds in self.time_below.items():
            lines.append(f"time below {name} ({self.thresholds[name]:g}): {seconds:.3f} s")
        for path, label in ((self.csv, "csv"), (self.figure, "figure"), (self.output_bag, "output bag")):
            if path is not None:
                lines.append(f"{label}: {path}")
        return "\n".join(lines)


@dataclass
class _Rows:
    """Columns of the CSV, filled sample by sample."""

    t: list = field(default_factory=list)
    stamp: list = field(default_factory=list)
    status: list = field(default_factory=list)
    contacts: list = field(default_factory=list)
    numbers: list = field(default_factory=list)  # 12 floats or None
    base: list = field(default_factory=list)

    def skipped(self, now: float, stamp: float, reason: str) -> None:
        """A sample that was not evaluated, with the reason."""
        self.t.append(now)
        self.stamp.append(stamp)
        self.status.append(reason)
        self.contacts.append("")
        self.numbers.append(None)
        self.base.append("")


def _typestore():
    """ROS 2 Jazzy's types: every topic the analysis reads is of a common_interfaces type, and
    :func:`_topics` checks each one's type by name."""
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_JAZZY)


def analyze_bag(bag: Path, config: PipelineConfig, out_dir: Path, *, write_bag: Optional[Path] = None,
                jobs: int = 1, progress: bool = False, figure: bool = True, name: str = "comanip") -> AnalysisSummary:
    """Analyse ``bag``; write ``<name>.csv`` and ``<name>.png`` into ``out_dir``. :raises BagError:."""
    from rosbags.rosbag2 import Reader

    bag = Path(bag)
    if not bag.exists():
        raise BagError(f"no bag at '{bag}'")
    config = replace(config, max_rate=0.0)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    summary = AnalysisSummary(str(bag), thresholds={k: v for k, v in (("area_warn", config.area_warn),
                                                                      ("area_error", config.area_error)) if v})
    try:
        reader = Reader(bag)
        reader.open()
    except Exception as exc:  # noqa: BLE001 - rosbags raises several kinds for unreadable bags
        raise BagError(f"cannot open bag '{bag}': {exc}") from exc
    try:
        rows = _replay(reader, config, summary, write_bag, jobs, progress)
    finally:
        reader.close()
    summary.csv = out_dir / f"{name}.csv"
    _write_csv(summary.csv, rows)
    _summarise(summary, rows, config)
    if figure:
        from .figure import plot_analysis

        summary.figure = out_dir / f"{name}.png"
        plot_analysis(summary.figure, rows, config, title=bag.name)
    return summary


def _absolute(topic: str) -> str:
    """A relative topic name as the node resolves it in the root namespace (bags store absolute ones)."""
    return topic if topic.startswith("/") else "/" + topic


def _topics(reader, config: PipelineConfig, need_description: bool) -> dict:
    """topic -> (role, argument), checking presence and types. :raises BagError:."""
    present = {c.topic: c.msgtype for c in reader.connections}
    roles = {}

    def want(topic, msgtype, role, arg=None, required=True):
        topic = _absolute(topic)
        if topic not in present:
            if required:
                raise BagError(f"topic '{topic}' ({msgtype}) is not in the bag; it has: "
                               f"{', '.join(sorted(present)) or 'no topics'}")
            return
        if present[topic] != msgtype:
            raise BagError(f"topic '{topic}' has type {present[topic]}, expected {msgtype}")
        roles[topic] = (role, arg)

    found = [t for t in map(_absolute, config.joint_states_topics) if t in present]
    if not found:
        raise BagError(f"none of the joint_states topics {list(config.joint_states_topics)} is in the bag; "
                       f"it has: {', '.join(sorted(present)) or 'no topics'}")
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


def _replay(reader, config: PipelineConfig, summary: AnalysisSummary, write_bag, jobs: int, progress: bool) -> _Rows:
    store = _typestore()
    types = MessageTypes.from_rosbags(store)
    pipeline = BalancePipeline(config, types)
    roles = _topics(reader, config, need_description=pipeline.robot is None)
    connections = [c for c in reader.connections if c.topic in roles]
    decoder = JointStateDecoder(store)
    writer = _OutputBag(write_bag, store, types, config) if write_bag is not None else None
    parallel = _Parallel(jobs, config) if jobs > 1 and writer is None else None  # jobs: processes in all
    if jobs > 1 and writer is not None:
        LOG.warning("--write-bag needs the messages of every cycle: analysing in one process")
    rows = _Rows()
    decoders = [decoder]
    handlers = {c.id: _handler(c, roles[c.topic], pipeline, store, decoders, rows, writer, parallel)
                for c in connections}
    counts = dict.fromkeys(handlers, 0)
    bar = _progress(reader, connections, progress)
    t0 = reader.start_time
    count = 0
    try:
        for connection, timestamp, raw in _messages(reader, connections, summary):
            count += 1
            if bar is not None and count % 500 == 0:
                bar.update(500)
            counts[connection.id] += 1
            handlers[connection.id](raw, (timestamp - t0) * 1e-9)
    finally:
        if bar is not None:
            bar.close()
    for c in connections:
        summary.messages[c.topic] += counts[c.id]
    if parallel is not None:
        parallel.finish(rows)
    if writer is not None:
        summary.output_bag = writer.close()
    summary.decoder_fallbacks = sum(d.fallbacks for d in decoders)
    summary.duration = (reader.end_time - t0) * 1e-9 if count else 0.0
    return rows


def _handler(connection, role: tuple, pipeline: BalancePipeline, store, decoders: list, rows: _Rows,
             writer, parallel):
    """The function that takes one raw message of ``connection`` and its time (s from the bag's
    start). ``decoders[0]`` decodes joint states; a decoder made here is appended."""
    role, arg = role
    decoder = decoders[0]
    topic, msgtype = connection.topic, connection.msgtype
    if role == "joints":
        if parallel is not None:
            return lambda raw, now: parallel.add_raw(pipeline, rows, topic, now, raw)  # decoded by the workers

        def on_joints(raw, now: float) -> None:
            try:
                sample = decoder.decode(raw)
            except Exception:  # noqa: BLE001 - a message the library cannot read: counted
                rows.skipped(now, math.nan, "undecodable")
                return
            _on_sample(pipeline, sample, now, rows, writer)

        return on_joints
    if role == "description":
        def on_description(raw, now: float) -> None:
            msg = _decoded(lambda r: store.deserialize_cdr(r, msgtype), raw, topic, msgtype, now)
            if parallel is not None and parallel.pool is not None:
                raise BagError(f"the robot description changes at {now:.3f} s: analyse this bag with --jobs 1")
            try:
                pipeline.set_robot_description(msg.data, f"{topic} in the bag")
            except ComanipError as exc:
                LOG.warning("robot description at %.3f s refused: %s", now, exc)

        return on_description
    decoders.append(ValueDecoder(store, msgtype))
    decode = decoders[-1].decode
    if role == "contact":
        on_value = pipeline.on_contact_value
        return lambda raw, now: on_value(arg, _decoded(decode, raw, topic, msgtype, now), now)
    on_values = pipeline.on_odometry_values if role == "odometry" else pipeline.on_imu_values
    return lambda raw, now: on_values(*_decoded(decode, raw, topic, msgtype, now), now)


def _decoded(decode, raw, topic: str, msgtype: str, now: float):
    try:
        return decode(raw)
    except Exception as exc:  # noqa: BLE001 - the state after it would be unknown
        raise BagError(f"cannot decode a {msgtype} message on '{topic}' at {now:.3f} s: {exc}") from exc


def _messages(reader, connections, summary: AnalysisSummary):
    """The bag's messages; damage met while reading them (not while using them) is a BagError."""
    iterator = reader.messages(connections=connections)
    count = 0
    while True:
        try:
            item = next(iterator)
        except StopIteration:
            return
        except Exception as exc:  # noqa: BLE001 - rosbags and its storage raise many kinds
            raise BagError(f"bag '{summary.bag}' is corrupt or truncated after {count} messages: "
                           f"{type(exc).__name__}: {exc}") from exc
        count += 1
        yield item


def _on_sample(pipeline: BalancePipeline, sample, now: float, rows: _Rows, writer) -> None:
    """Evaluate one joint_states sample with the state in force now; one row either way."""
    stamp = sample.header.stamp
    stamp_s = stamp.sec + stamp.nanosec * 1e-9
    result = pipeline.on_joint_state(sample, now, messages=writer is not None)
    if result is None:
        rows.skipped(now, stamp_s, pipeline.last_reason)
        return
    _, numbers, contacts, base = _row_values(result)
    rows.t.append(now)
    rows.stamp.append(stamp_s)
    rows.status.append("ok")
    rows.contacts.append(contacts)
    rows.numbers.append(numbers)
    rows.base.append(base)
    if writer is not None:
        writer.write_cycle(pipeline, result, now)


def _row_values(result) -> tuple:
    """(status, numbers, contacts, base source) of an evaluated sample; numbers are r1 r2 r3, axes
    quaternion, centre (output frame), area, volume."""
    e = result.ellipsoid
    radii, quat, center = output_frame(e, result.rotation)
    numbers = (*radii, *quat, *center, float(e.horizontal_area), float(e.volume))
    return "ok", numbers, "|".join(c.frame for c in result.contacts), result.base.source


def _write_csv(path: Path, rows: _Rows) -> None:
    with open(path, "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(CSV_COLUMNS)
        empty = ("",) * 12
        for t, stamp, status, contacts, numbers, base in zip(rows.t, rows.stamp, rows.status, rows.contacts,
                                                           rows.numbers, rows.base):
            fields = (_NUMBERS % numbers).split(",") if numbers is not None else empty
            writer.writerow((f"{t:.6f}", f"{stamp:.9f}", status, contacts, *fields, base))


def _summarise(summary: AnalysisSummary, rows: _Rows, config: PipelineConfig) -> None:
    summary.samples_read = len(rows.t)
    summary.skipped = Counter(s for s in rows.status if s != "ok")
    summary.evaluated = summary.samples_read - sum(summary.skipped.values())
    areas = [(t, n[10]) for t, n, s in zip(rows.t, rows.numbers, rows.status) if s == "ok"]
    if not areas:
        return
    values = [a for _, a in areas]
    summary.area = {"min": min(values), "median": statistics.median(values), "max": max(values)}
    times = [t for t, _ in areas]
    dts = np.diff(times)
    typical = float(np.median(dts)) if len(dts) else 0.0
    dts = np.append(dts, typical)
    for name, threshold in summary.thresholds.items():
        summary.time_below[name] = float(sum(dt for dt, a in zip(dts, values) if a < threshold))


def _progress(reader, connections, enabled: bool):
    if not enabled:
        return None
    try:
        from tqdm import tqdm
    except ImportError:
        return None
    total = sum(c.msgcount for c in connections)
    return tqdm(total=total, unit="msg", file=sys.stderr, desc="analyzing", mininterval=0.5)


# ---------------------------------------------------------------------------- output bag
class _OutputBag:
    """The node's output topics, written as a bag (mcap) that Foxglove or ``ros2 bag play`` shows."""

    def __init__(self, path: Path, store, types: MessageTypes, config: PipelineConfig):
        from rosbags.rosbag2 import StoragePlugin, Writer

        self.path = Path(path)
        if self.path.exists():
            raise BagError(f"output bag '{self.path}' exists already")
        self.store, self.types, self.config = store, types, config
        self.writer = Writer(self.path, version=9, storage_plugin=StoragePlugin.MCAP)
        self.writer.open()
        topics = {"/comanip/radii": "geometry_msgs/msg/Vector3Stamped", "/comanip/axes": "geometry_msgs/msg/PoseStamped",
                  "/comanip/center": "geometry_msgs/msg/Vector3Stamped",
                  "/comanip/horizontal_area": "std_msgs/msg/Float64",
                  "/comanip/markers": "visualization_msgs/msg/MarkerArray",
                  "/diagnostics": "diagnostic_msgs/msg/DiagnosticArray"}
        self.connections = {t: self.writer.add_connection(t, m, typestore=store) for t, m in topics.items()}
        self._next_markers = self._next_diagnostics = 0.0
        self._t0 = None

    def _write(self, topic: str, msg, now: float) -> None:
        self.writer.write(self.connections[topic], int(round(now * 1e9)) + 1,
                          self.store.serialize_cdr(msg, msg.__msgtype__))

    def write_cycle(self, pipeline: BalancePipeline, result, now: float) -> None:
        for topic, msg in (("/comanip/radii", result.radii), ("/comanip/axes", result.axes),
                           ("/comanip/center", result.center), ("/comanip/horizontal_area", result.horizontal_area)):
            self._write(topic, msg, now)
        if now >= self._next_markers:
            markers = pipeline.markers(now)
            if markers is not None:
                self._write("/comanip/markers", markers, now)
            self._next_markers = now + 1.0 / self.config.marker_rate
        if now >= self._next_diagnostics:
            if self._t0 is not None:
                self._write("/diagnostics", pipeline.diagnostics(now), now)
            else:
                pipeline.window.reset(now)
            self._t0 = now
            self._next_diagnostics = now + 1.0 / self.config.diagnostics_rate

    def close(self) -> Path:
        self.writer.close()
        return self.path


# ---------------------------------------------------------------------------- several processes
_WORKER: dict = {}


def _worker_init(config: PipelineConfig, urdf: str) -> None:
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    _WORKER["pipeline"] = BalancePipeline(replace(config, robot_description=urdf, urdf_path=""),
                                          MessageTypes.from_rosbags(store))
    _WORKER["decoder"] = JointStateDecoder(store)


def _worker_run(carry_in: list, samples: list, sets: list):
    """Decode, merge and evaluate a batch of joint_states samples exactly as :func:`_on_sample`
    would, given the state the main process recorded for each; returns one row part per sample."""
    from ..core.contacts import Contact
    from ..pipeline.joints import JointStateMerger

    pipeline, decoder = _WORKER["pipeline"], _WORKER["decoder"]
    pipeline.merger = JointStateMerger(pipeline.robot, pipeline.config.joint_timeout)
    pipeline.merger.warned_unknown = _WORKER.setdefault("warned", set())  # warn once per worker, not per batch
    for now, raw in carry_in:  # the last message of every stream before the batch
        try:
            pipeline.merger.update(decoder.decode(raw), now)
        except ComanipError:
            pass
    contact_sets = [tuple(Contact(f, k) for f, k in cset) for cset in sets]
    out = []
    for now, raw, set_index, measurements in samples:
        try:
            sample = decoder.decode(raw)
        except Exception:  # noqa: BLE001 - as in the main loop
            out.append((math.nan, "undecodable", None, "", ""))
            continue
        stamp = sample.header.stamp
        pipeline.base.set_measurements(measurements)
        result = pipeline.on_joint_state(sample, now, messages=False, contacts=contact_sets[set_index])
        if result is None:
            out.append((stamp.sec + stamp.nanosec * 1e-9, pipeline.last_reason, None, "", ""))
        else:
            out.append((stamp.sec + stamp.nanosec * 1e-9, *_row_values(result)))
    return out


class _Parallel:
    """``jobs`` processes in all. This one reads the bag, keeps the contact and base state (cheap,
    sequential) and records, for each joint_states sample, its raw bytes and the state in force at
    its time; ``jobs - 1`` workers decode, merge and evaluate batches of samples, so each sample
    gets exactly what the one-process analysis gives it."""

    BATCH = 1000

    def __init__(self, jobs: int, config: PipelineConfig):
        self.workers, self.config = jobs - 1, config
        self.pool = None
        self.pending: list = []
        self.last_raw: dict = {}  # topic -> (now, raw) of its last message
        self.carry_in: list = []
        self._reset()

    def _reset(self) -> None:
        self.index, self.samples = [], []
        self.sets: dict = {}
        self.carry_in = sorted(self.last_raw.values(), key=lambda x: x[0])

    def add_raw(self, pipeline: BalancePipeline, rows: _Rows, topic: str, now: float, raw) -> None:
        if self.pool is None:
            self._start(pipeline)
        contacts = pipeline.monitor.active(now)
        key = tuple((c.frame, c.kind) for c in contacts)
        raw = bytes(raw)
        self.samples.append((now, raw, self.sets.setdefault(key, len(self.sets)), pipeline.base.measurements))
        self.last_raw[topic] = (now, raw)
        rows.skipped(now, math.nan, "pending")
        self.index.append(len(rows.t) - 1)
        if len(self.samples) >= self.BATCH:
            self._submit()

    def _submit(self) -> None:
        if not self.samples:
            return
        future = self.pool.submit(_worker_run, self.carry_in, self.samples, list(self.sets))
        self.pending.append((self.index, future))
        self._reset()
        if len(self.pending) > 4 * self.workers:  # bounded memory: do not read far ahead of the workers
            concurrent.futures.wait([f for _, f in self.pending[:-2 * self.workers]])

    def _start(self, pipeline: BalancePipeline) -> None:
        if pipeline.robot is None:
            raise BagError("no robot model before the first joint_states sample: cannot start the workers")
        urdf = pipeline.urdf_text
        context = multiprocessing.get_context("spawn")  # no fork of Pinocchio state
        # An executor, not a Pool: a worker that dies raises BrokenProcessPool instead of hanging.
        self.pool = concurrent.futures.ProcessPoolExecutor(self.workers, mp_context=context,
                                                           initializer=_worker_init, initargs=(self.config, urdf))

    def finish(self, rows: _Rows) -> None:
        if self.pool is None:
            return
        self._submit()
        try:
            for indices, job in self.pending:
                for index, (stamp_s, status, numbers, contacts, base) in zip(indices, job.result()):
                    rows.stamp[index], rows.status[index], rows.numbers[index] = stamp_s, status, numbers
                    rows.contacts[index], rows.base[index] = contacts, base
        except concurrent.futures.process.BrokenProcessPool as exc:
            raise BagError(f"a worker process died ({exc}); run with --jobs 1") from exc
        finally:
            self.pool.shutdown(wait=True, cancel_futures=True)


__all__ = ["AnalysisSummary", "BagError", "CSV_COLUMNS", "analyze_bag"]
