"""``comanip analyze``: replay a rosbag2 recording through the pipeline, sample by sample.

The bag is read with ``rosbags`` (both storage formats: mcap, the Jazzy default, and sqlite3). Every
message of the configured topics goes to the same :class:`~comanip_ros.pipeline.BalancePipeline`
the node uses, in log-time order, with ``now`` = the message's log time: each joint_states sample is
evaluated with the contact and base state in force at that time. Every joint_states sample becomes
one CSV row, evaluated (``status = ok``) or not (``status`` = the reason), so the summary accounts for
all of them. The pipeline's ``max_rate`` does not apply: every sample is evaluated.

Each sample's inputs are prepared in order (:meth:`BalancePipeline.take_joint_state` and
:meth:`~BalancePipeline.prepare`: the joint, contact and base state at its time) and evaluated
(:meth:`~BalancePipeline.finish`) in blocks, so that the evaluations run back to back with their
working set in the cache; with ``jobs > 1`` worker processes evaluate the blocks while this one
reads on. With ``--write-bag`` each sample is evaluated at once, as in the node.
"""

from __future__ import annotations

import concurrent.futures
import gc
import logging
import math
import multiprocessing
import sys
from collections import Counter
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Optional

import numpy as np

from ..conversion.messages import MessageTypes
from ..conversion.outputs import output_frames
from ..exceptions import ComanipError
from ..pipeline import BalancePipeline, PipelineConfig
from ..pipeline.base import BaseState
from ..pipeline.pipeline import PreparedState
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
    """Columns of the CSV, one entry per joint_states sample; the numbers (r1 r2 r3, axes
    quaternion, centre, area, volume) arrive in blocks, NaN where a sample was not evaluated."""

    t: list = field(default_factory=list)
    stamp: list = field(default_factory=list)
    status: list = field(default_factory=list)
    contacts: list = field(default_factory=list)  # tuples of Contact, () when not evaluated
    base: list = field(default_factory=list)
    blocks: list = field(default_factory=list)  # (row indices, (n, 12) numbers)
    numbers: Optional[np.ndarray] = None  # (rows, 12), made by close()

    def skipped(self, now: float, stamp: float, reason: str) -> None:
        """A sample that was not evaluated, with the reason."""
        self.t.append(now)
        self.stamp.append(stamp)
        self.status.append(reason)
        self.contacts.append(())
        self.base.append("")

    def prepared(self, now: float, stamp: float, prepared: PreparedState) -> int:
        """A sample about to be evaluated (``status`` ok unless the evaluation fails); its index."""
        self.t.append(now)
        self.stamp.append(stamp)
        self.status.append("ok")
        self.contacts.append(prepared.contacts)
        self.base.append(prepared.base.source)
        return len(self.t) - 1

    def evaluated(self, indices: list, numbers: np.ndarray, failures: dict) -> None:
        """Numbers for the rows ``indices``; ``failures``: position in the block -> reason."""
        self.blocks.append((indices, numbers))
        for k, reason in failures.items():
            self.status[indices[k]], self.contacts[indices[k]], self.base[indices[k]] = reason, (), ""

    def close(self) -> None:
        self.numbers = np.full((len(self.t), 12), math.nan)
        for indices, numbers in self.blocks:
            self.numbers[indices] = numbers
        self.blocks = []

    def contact_labels(self) -> list:
        """The ``contacts`` column: frames joined by ``|``."""
        labels: dict = {}  # id -> (tuple, label): the tuples are few and kept alive here
        out = []
        for contacts in self.contacts:
            entry = labels.get(id(contacts))
            if entry is None:
                entry = labels[id(contacts)] = (contacts, "|".join(c.frame for c in contacts))
            out.append(entry[1])
        return out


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
    # The objects made so far (typestore, model, modules) live to the end: keep the collector's
    # full passes, frequent at 1 kHz of evaluations, from walking them all again and again.
    gc.freeze()
    try:
        rows = _replay(reader, config, summary, write_bag, jobs, progress)
    finally:
        reader.close()
        gc.unfreeze()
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
    if jobs > 1 and writer is not None:
        LOG.warning("--write-bag needs the messages of every cycle: analysing in one process")
        jobs = 1
    rows = _Rows()
    evaluator = _Evaluator(pipeline, rows, config, writer, workers=jobs - 1)  # jobs: processes in all
    if writer is None and sum(1 for role, _ in roles.values() if role == "joints") == 1:
        evaluator.joint_block = _JointBlock(pipeline, decoder, evaluator)
    decoders = [decoder]
    handlers = {c.id: _handler(c, roles[c.topic], pipeline, store, decoders, evaluator)
                for c in connections}
    counts = dict.fromkeys(handlers, 0)
    bar = _progress(reader, connections, progress)
    t0 = reader.start_time
    count = 0
    try:
        messages = reader.messages(connections=connections)
        while True:
            try:
                connection, timestamp, raw = next(messages)
            except StopIteration:
                break
            except Exception as exc:  # noqa: BLE001 - rosbags and its storage raise many kinds
                raise BagError(f"bag '{summary.bag}' is corrupt or truncated after {count} messages: "
                               f"{type(exc).__name__}: {exc}") from exc
            count += 1
            cid = connection.id
            counts[cid] += 1
            handlers[cid](raw, (timestamp - t0) * 1e-9)
            if bar is not None and not count % 500:
                bar.update(500)
        evaluator.close()
    finally:
        if bar is not None:
            bar.close()
        evaluator.shutdown()
    for c in connections:
        summary.messages[c.topic] += counts[c.id]
    rows.close()
    if writer is not None:
        summary.output_bag = writer.close()
    summary.decoder_fallbacks = sum(d.fallbacks for d in decoders)
    summary.duration = (reader.end_time - t0) * 1e-9 if count else 0.0
    return rows


def _handler(connection, role: tuple, pipeline: BalancePipeline, store, decoders: list, evaluator: "_Evaluator"):
    """The function that takes one raw message of ``connection`` and its time (s from the bag's
    start). ``decoders[0]`` decodes joint states; a decoder made here is appended."""
    role, arg = role
    topic, msgtype = connection.topic, connection.msgtype
    if role == "joints" and evaluator.joint_block is not None:
        return evaluator.joint_block.add
    if role == "joints":
        decode, rows = decoders[0].decode, evaluator.rows
        take, prepare, add = pipeline.take_joint_state, pipeline.prepare, evaluator.add

        def on_joints(raw, now: float) -> None:
            try:
                sample = decode(raw)
            except Exception:  # noqa: BLE001 - a message the library cannot read: counted
                rows.skipped(now, math.nan, "undecodable")
                return
            stamp = sample.header.stamp
            stamp_s = stamp.sec + stamp.nanosec * 1e-9
            prepared = prepare(now) if take(sample, now) else None
            if prepared is None:
                rows.skipped(now, stamp_s, pipeline.last_reason)
            else:
                add(rows.prepared(now, stamp_s, prepared), prepared, stamp, now)

        return on_joints
    if role == "description":
        def on_description(raw, now: float) -> None:
            msg = _decoded(lambda r: store.deserialize_cdr(r, msgtype), raw, topic, msgtype, now)
            evaluator.model_changes(now)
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


def _write_csv(path: Path, rows: _Rows) -> None:
    evaluated = "%.6f,%.9f,%s,%s," + ",".join(["%.9g"] * 12) + ",%s\n"
    skipped = "%.6f,%.9f,%s,,," + "," * 11 + "\n"
    lines = [",".join(CSV_COLUMNS) + "\n"]
    for t, stamp, status, contacts, numbers, base in zip(rows.t, rows.stamp, rows.status, rows.contact_labels(),
                                                       rows.numbers.tolist(), rows.base):
        lines.append(evaluated % (t, stamp, status, contacts, *numbers, base) if status == "ok"
                     else skipped % (t, stamp, status))
    with open(path, "w", newline="") as f:
        f.writelines(lines)


def _summarise(summary: AnalysisSummary, rows: _Rows, config: PipelineConfig) -> None:
    summary.samples_read = len(rows.t)
    summary.skipped = Counter(s for s in rows.status if s != "ok")
    summary.evaluated = summary.samples_read - sum(summary.skipped.values())
    ok = np.array([s == "ok" for s in rows.status], dtype=bool)
    if not ok.any():
        return
    values = rows.numbers[ok, 10]
    summary.area = {"min": float(values.min()), "median": float(np.median(values)), "max": float(values.max())}
    times = np.asarray(rows.t)[ok]
    dts = np.diff(times)
    dts = np.append(dts, float(np.median(dts)) if len(dts) else 0.0)
    for name, threshold in summary.thresholds.items():
        summary.time_below[name] = float(dts[values < threshold].sum())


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


# ---------------------------------------------------------------------------- evaluation in blocks
class _Numbers:
    """The CSV numbers of ``n`` evaluations, taken from each result as it comes (so that its
    arrays are freed at once) and put in the output frame together (:func:`output_frames`)."""

    def __init__(self, n: int):
        self.radii, self.centers = np.zeros((n, 3)), np.zeros((n, 3))
        self.axes, self.rotations = np.zeros((n, 3, 3)), np.zeros((n, 3, 3))
        self.area, self.volume = np.zeros(n), np.zeros(n)
        self.failed = np.zeros(n, dtype=bool)

    def put(self, k: int, result) -> None:
        """Row ``k``: a CycleResult, or None (failed: a NaN row)."""
        if result is None:
            self.failed[k] = True
            return
        e = result.ellipsoid
        self.radii[k], self.axes[k], self.centers[k], self.rotations[k] = e.radii, e.axes, e.center, result.rotation
        self.area[k], self.volume[k] = e.horizontal_area, e.volume

    def array(self) -> np.ndarray:
        """(n, 12): r1 r2 r3, axes quaternion, centre (output frame), area, volume."""
        numbers = np.column_stack((output_frames(self.radii, self.axes, self.centers, self.rotations),
                                   self.area, self.volume))
        numbers[self.failed] = math.nan
        return numbers


def _evaluate(pipeline: BalancePipeline, q: np.ndarray, v: np.ndarray, contacts: list, bases: list,
              stamps: list, nows: list) -> tuple[np.ndarray, dict]:
    """Evaluate a block of prepared samples, back to back; (numbers, failures by position)."""
    finish = pipeline.finish
    numbers, failures = _Numbers(len(nows)), {}
    for k, (contact_set, base, stamp, now) in enumerate(zip(contacts, bases, stamps, nows)):
        result = finish(PreparedState(q[k], v[k], contact_set, base), stamp, now, False)
        if result is None:
            failures[k] = pipeline.last_reason
        numbers.put(k, result)
    return numbers.array(), failures


_WORKER: dict = {}


def _worker_init(config: PipelineConfig, urdf: str) -> None:
    from rosbags.typesys import Stores, get_typestore

    _WORKER["pipeline"] = BalancePipeline(replace(config, robot_description=urdf, urdf_path=""),
                                          MessageTypes.from_rosbags(get_typestore(Stores.ROS2_JAZZY)))


def _worker_evaluate(q: np.ndarray, v: np.ndarray, sets: list, set_index: list, rotations: np.ndarray, nows: list):
    """:func:`_evaluate` of a block sent compactly: the distinct contact sets and each sample's
    index into them; of the base state only its rotation, all that an evaluation reads of it."""
    contacts = [sets[i] for i in set_index]
    bases = [BaseState(rotation=R) for R in rotations]
    return _evaluate(_WORKER["pipeline"], q, v, contacts, bases, [None] * len(nows), nows)


class _JointBlock:
    """The joint_states messages of the bag's one joint topic, read ahead in blocks of ``SIZE``:
    each kept raw with its time and the contact set and base measurements in force then, and all
    decoded and taken through the pipeline at once. The messages that name every joint with one
    layout (a recording's usual stream) go through :meth:`BalancePipeline.prepare_rows`, numpy
    over the block; any other goes through :meth:`~BalancePipeline.take_joint_state` and
    :meth:`~BalancePipeline.prepare` with the state recorded for it, so each gets what it would
    get message by message (the tests compare both)."""

    SIZE = 256

    def __init__(self, pipeline: BalancePipeline, decoder: JointStateDecoder, evaluator: "_Evaluator"):
        self.pipeline, self.decoder, self.evaluator = pipeline, decoder, evaluator
        self.monitor = pipeline.monitor
        self._clear()

    def _clear(self) -> None:
        self.raws, self.nows, self.contacts, self.measurements = [], [], [], []

    def add(self, raw, now: float) -> None:
        self.raws.append(raw)
        self.nows.append(now)
        self.contacts.append(self.monitor.active(now))
        self.measurements.append(self.pipeline.base.measurements)
        if len(self.raws) == self.SIZE:
            self.flush()

    def flush(self) -> None:
        raws, nows, contacts, measurements = self.raws, self.nows, self.contacts, self.measurements
        if not raws:
            return
        self._clear()
        pipeline, rows, n = self.pipeline, self.evaluator.rows, len(raws)
        fast, block, mapping = np.zeros(n, dtype=bool), None, None
        if pipeline.robot is not None and not pipeline.config.max_rate:
            block = self.decoder.decode_block(raws)
        if block is not None and len(block.rows):
            mapping = pipeline.merger.complete_mapping(block.names, block.position.shape[1], block.velocity.shape[1])
        if mapping is not None:
            finite = np.isfinite(block.position).all(axis=1) & np.isfinite(block.velocity).all(axis=1)
            fast[block.rows[finite]] = True
            where = np.full(n, -1)
            where[block.rows] = np.arange(len(block.rows))
            stamps = block.sec + block.nanosec * 1e-9
        start = len(rows.t)
        evaluable, prepared_q, prepared_v, bases = [], [], [], []
        k = 0
        while k < n:
            if fast[k]:  # a run of messages that each carry the whole joint state
                end = k + 1
                while end < n and fast[end]:
                    end += 1
                b = where[k:end]  # rows of the block, consecutive
                q, v, run_bases = pipeline.prepare_rows(mapping, block.position[b], block.velocity[b], nows[k:end],
                                                        contacts[k:end], measurements[k:end])
                for j in range(k, end):
                    rows.t.append(nows[j])
                    rows.stamp.append(float(stamps[where[j]]))
                    rows.status.append("ok")
                    rows.contacts.append(contacts[j])
                    rows.base.append(run_bases[j - k].source)
                evaluable.extend(range(start + k, start + end))
                prepared_q.append(q)
                prepared_v.append(v)
                bases.extend(run_bases)
                k = end
                continue
            prepared = self._one(raws[k], nows[k], contacts[k], measurements[k])
            if prepared is not None:
                evaluable.append(start + k)
                prepared_q.append(prepared.q[None, :].copy())
                prepared_v.append(prepared.v[None, :].copy())
                bases.append(prepared.base)
            k += 1
        if evaluable:
            self.evaluator.submit(evaluable, np.vstack(prepared_q), np.vstack(prepared_v),
                                  [rows.contacts[i] for i in evaluable], bases, [None] * len(evaluable),
                                  [rows.t[i] for i in evaluable])

    def _one(self, raw, now: float, contacts: tuple, measurements: tuple) -> Optional[PreparedState]:
        """One message, as :func:`_handler`'s ``on_joints`` takes it, with the recorded state."""
        pipeline, rows = self.pipeline, self.evaluator.rows
        try:
            sample = self.decoder.decode(raw)
        except Exception:  # noqa: BLE001 - a message the library cannot read: counted
            rows.skipped(now, math.nan, "undecodable")
            return None
        stamp = sample.header.stamp
        stamp_s = stamp.sec + stamp.nanosec * 1e-9
        prepared = None
        if pipeline.take_joint_state(sample, now):
            current = pipeline.base.measurements
            pipeline.base.set_measurements(measurements)
            prepared = pipeline.prepare(now, contacts)
            pipeline.base.set_measurements(current)
        if prepared is None:
            rows.skipped(now, stamp_s, pipeline.last_reason)
            return None
        rows.prepared(now, stamp_s, prepared)
        return prepared


class _Evaluator:
    """Evaluates prepared samples in blocks of ``BLOCK``: in this process, or with ``workers``
    worker processes, each with its own pipeline built from the same URDF and parameters, so each
    sample gets exactly what :meth:`BalancePipeline.on_joint_state` would give it. With an output
    bag every sample is evaluated at once, in order, so the markers and diagnostics written after it
    see the node's state."""

    BLOCK = 256

    def __init__(self, pipeline: BalancePipeline, rows: _Rows, config: PipelineConfig, writer, workers: int = 0):
        self.pipeline, self.rows, self.config, self.writer = pipeline, rows, config, writer
        self.workers = max(int(workers), 0)
        self.joint_block: Optional[_JointBlock] = None  # joint_states read ahead, when the bag allows
        self.pool = None
        self.pending: list = []  # (row indices, future)
        self._new_block()

    def _new_block(self) -> None:
        robot = self.pipeline.robot
        self.n = 0
        self.indices: list = []
        self.contacts: list = []
        self.bases: list = []
        self.stamps: list = []
        self.nows: list = []
        self.q = np.empty((self.BLOCK, robot.nq)) if robot is not None else None
        self.v = np.empty((self.BLOCK, robot.nv)) if robot is not None else None

    def add(self, index: int, prepared: PreparedState, stamp, now: float) -> None:
        if self.writer is not None:
            result = self.pipeline.finish(prepared, stamp, now, messages=True)
            numbers = _Numbers(1)
            numbers.put(0, result)
            self.rows.evaluated([index], numbers.array(), {0: self.pipeline.last_reason} if result is None else {})
            if result is not None:
                self.writer.write_cycle(self.pipeline, result, now)
            return
        if self.q is None or self.q.shape[1] != prepared.q.size:
            self.flush()
            self._new_block()
        n = self.n
        self.q[n] = prepared.q  # the pipeline's buffers: copied
        self.v[n] = prepared.v
        self.indices.append(index)
        self.contacts.append(prepared.contacts)
        self.bases.append(prepared.base)
        self.stamps.append(stamp)
        self.nows.append(now)
        self.n = n + 1
        if self.n == self.BLOCK:
            self.flush()

    def flush(self) -> None:
        """Evaluate (or hand to a worker) the block so far."""
        if not self.n:
            return
        self.submit(self.indices, self.q[:self.n], self.v[:self.n], self.contacts, self.bases, self.stamps, self.nows)
        self._new_block()

    def submit(self, indices: list, q: np.ndarray, v: np.ndarray, contacts: list, bases: list, stamps: list,
               nows: list) -> None:
        """Evaluate (or hand to a worker) prepared samples: rows ``q``, ``v`` and the lists, in order."""
        if self.workers:
            if self.pool is None:
                self._start()
            sets: dict = {}  # id -> (index, contact set): the monitor's few cached tuples
            set_index = [sets.setdefault(id(c), (len(sets), c))[0] for c in contacts]
            rotations = np.array([b.rotation for b in bases])
            future = self.pool.submit(_worker_evaluate, q, v, [c for _, c in sets.values()], set_index, rotations,
                                      nows)
            self.pending.append((indices, future))
            if len(self.pending) > 4 * self.workers:  # bounded memory: do not read far ahead of the workers
                self._collect(len(self.pending) - 2 * self.workers)
        else:
            numbers, failures = _evaluate(self.pipeline, q, v, contacts, bases, stamps, nows)
            self.rows.evaluated(indices, numbers, failures)

    def model_changes(self, now: float) -> None:
        """Called before the robot model changes: what was prepared with the old one is evaluated now."""
        if self.pool is not None:
            raise BagError(f"the robot description changes at {now:.3f} s: analyse this bag with --jobs 1")
        if self.joint_block is not None:
            self.joint_block.flush()
        self.flush()

    def _start(self) -> None:
        context = multiprocessing.get_context("spawn")  # no fork of Pinocchio state
        # An executor, not a Pool: a worker that dies raises BrokenProcessPool instead of hanging.
        self.pool = concurrent.futures.ProcessPoolExecutor(
            self.workers, mp_context=context, initializer=_worker_init,
            initargs=(self.config, self.pipeline.urdf_text))

    def _collect(self, count: int) -> None:
        done, self.pending = self.pending[:count], self.pending[count:]
        try:
            for indices, future in done:
                self.rows.evaluated(indices, *future.result())
        except concurrent.futures.process.BrokenProcessPool as exc:
            raise BagError(f"a worker process died ({exc}); run with --jobs 1") from exc

    def close(self) -> None:
        """Evaluate what is left and collect every block."""
        if self.joint_block is not None:
            self.joint_block.flush()
        self.flush()
        self._collect(len(self.pending))

    def shutdown(self) -> None:
        if self.pool is not None:
            self.pool.shutdown(wait=True, cancel_futures=True)
            self.pool = None


__all__ = ["AnalysisSummary", "BagError", "CSV_COLUMNS", "analyze_bag"]
