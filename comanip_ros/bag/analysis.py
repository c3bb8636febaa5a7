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

import gc
import logging
import os
import sys
import tempfile
from collections import Counter
from dataclasses import replace
from pathlib import Path
from typing import Optional


from ..conversion.messages import MessageTypes
from ..exceptions import BagError, ComanipError, OutputError
from ..pipeline import BalancePipeline, PipelineConfig
from ..conversion.cdr import JointStateDecoder, ValueDecoder
from .columns import CSV_COLUMNS, csv_columns, stamp_text, write_csv
from .output_bag import OutputBag
from .replay import BlockEvaluator, JointReadAhead, prepare_sample
from .rows import SampleRows
from .summary import AnalysisSummary, summarise

LOG = logging.getLogger(__name__)

JOINT_STATE = "sensor_msgs/msg/JointState"
EXPECTED_TYPES = {"bool": "std_msgs/msg/Bool", "wrench": "geometry_msgs/msg/WrenchStamped"}


def _typestore():
    """ROS 2 Jazzy's types: every topic the analysis reads is of a common_interfaces type, and
    :func:`_topics` checks each one's type by name."""
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_JAZZY)


def analyze_bag(bag: Path, config: PipelineConfig, out_dir: Path, *, write_bag: Optional[Path] = None,
                jobs: int = 1, progress: bool = False, figure: bool = True, name: str = "comanip",
                feasible_every: int = 1, table_format: str = "csv") -> AnalysisSummary:
    """Analyse ``bag``; write ``<name>.csv`` (``<name>.parquet`` with ``table_format`` parquet:
    tables.py) and ``<name>.png`` into ``out_dir``.

    Every output place is checked before the analysis starts. :raises BagError: (the bag),
    :raises OutputError: (an output place), :raises ModelError: (the URDF)."""
    from rosbags.rosbag2 import Reader

    if not isinstance(config, PipelineConfig):
        raise BagError(f"config must be a PipelineConfig (PipelineConfig.from_parameters(...)), "
                       f"not {type(config).__name__}")
    if isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 1:
        raise BagError(f"jobs must be a whole number of processes, at least 1; got {jobs!r}")
    if isinstance(feasible_every, bool) or not isinstance(feasible_every, int) or feasible_every < 1:
        raise BagError(f"feasible_every must be a whole number of samples, at least 1; got {feasible_every!r}")
    if not isinstance(name, str) or not name or name in (".", "..") or Path(name).name != name:
        raise BagError(f"name must be a plain file name (the CSV and figure are <name>.csv, <name>.png), got {name!r}")
    if table_format not in ("csv", "parquet"):
        raise BagError(f"table_format must be 'csv' or 'parquet', got {table_format!r}")
    if table_format == "parquet":  # a missing pyarrow is found now, not after the analysis
        from .tables import require_pyarrow

        require_pyarrow()
    bag = _path(bag, "bag")
    if not bag.exists():
        raise BagError(f"no bag at '{bag}'")
    out_dir = prepare_output_dir(_path(out_dir, "out_dir"),
                                 [f"{name}.{table_format}"] + ([f"{name}.png"] if figure else []))
    if write_bag is not None:
        write_bag = check_new_bag(_path(write_bag, "write_bag"))
    config = replace(config, max_rate=0.0)
    thresholds = [("area_warn", config.area_warn), ("area_error", config.area_error)]
    if config.feasible_set in ("torque", "friction"):
        thresholds += [("guaranteed_acceleration_warn", config.guaranteed_acceleration_warn),
                       ("guaranteed_acceleration_error", config.guaranteed_acceleration_error)]
    summary = AnalysisSummary(str(bag), thresholds={k: v for k, v in thresholds if v})
    try:
        reader = Reader(bag)
        reader.open()
    except Exception as exc:  # noqa: BLE001 - rosbags raises several kinds for unreadable bags
        raise BagError(f"cannot open bag '{bag}': {_one_line(exc, bag)}") from exc
    # The objects made so far (typestore, model, modules) live to the end: keep the collector's
    # full passes, frequent at 1 kHz of evaluations, from walking them all again and again.
    gc.freeze()
    try:
        rows = _replay(reader, config, summary, write_bag, jobs, progress, feasible_every)
    finally:
        reader.close()
        gc.unfreeze()
    table = out_dir / f"{name}.{table_format}"
    try:
        if table_format == "parquet":
            from .tables import write_samples

            summary.parquet = write_samples(table, rows, bag=str(bag))
        else:
            summary.csv = table
            write_csv(table, rows)
    except OSError as exc:
        raise OutputError(f"cannot write '{table}': {exc.strerror or exc}") from exc
    summarise(summary, rows)
    summary.rows = rows
    if figure:
        from .figure import plot_analysis

        summary.figure = out_dir / f"{name}.png"
        try:
            plot_analysis(summary.figure, rows, config, title=bag.name)
        except OSError as exc:
            raise OutputError(f"cannot write '{summary.figure}': {exc.strerror or exc}") from exc
    return summary


def _path(value, name: str) -> Path:
    if isinstance(value, (str, os.PathLike)) and not isinstance(value, bytes) and str(value):
        return Path(value)
    raise BagError(f"{name} must be a path, got {value!r}")


def _one_line(exc: BaseException, bag: Path) -> str:
    """The reason of an error as one line; a YAML error in the bag's metadata as its file,
    line, column and problem."""
    seen, e = set(), exc
    while e is not None and id(e) not in seen:
        seen.add(id(e))
        mark, problem = getattr(e, "problem_mark", None), getattr(e, "problem", None)
        if mark is not None and problem:
            where = bag / "metadata.yaml" if bag.is_dir() else bag
            return f"{where} line {mark.line + 1}, column {mark.column + 1}: {problem}"
        e = e.__cause__ or e.__context__
    return " ".join(str(exc).split())


def prepare_output_dir(path: Path, files=()) -> Path:
    """Create the output folder ``path`` if needed and check that it and ``files`` in it can be
    written, before any work. :raises OutputError: naming the place and the reason."""
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise OutputError(f"output folder '{path}' is a file, not a folder")
    try:
        path.mkdir(parents=True, exist_ok=True)
    except (FileExistsError, NotADirectoryError):
        blocker = next((p for p in reversed(path.parents) if p.exists() and not p.is_dir()), None)
        raise OutputError(f"cannot create the output folder '{path}': '{blocker or path}' is a file") from None
    except OSError as exc:
        raise OutputError(f"cannot create the output folder '{path}': {exc.strerror or exc}") from exc
    try:  # os.access is not enough (root, read-only or special file systems): try it
        fd, probe = tempfile.mkstemp(prefix=".comanip-", dir=path)
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        raise OutputError(f"output folder '{path}' is not writable: {exc.strerror or exc}") from exc
    for name in files:
        target = path / name
        if target.is_dir():
            raise OutputError(f"cannot write '{target}': it is a folder")
        if target.exists():
            try:
                open(target, "ab").close()  # appends nothing: the file is kept as it is
            except OSError as exc:
                raise OutputError(f"cannot write '{target}': {exc.strerror or exc}") from exc
    return path


def check_new_bag(path: Path) -> Path:
    """``path`` can be a new output bag: it does not exist and its nearest existing parent is a
    writable folder. :raises OutputError:."""
    path = Path(path)
    if path.exists() or path.is_symlink():
        raise OutputError(f"output bag '{path}' exists already")
    parent = next((p for p in path.absolute().parents if p.exists()), None)
    if parent is None or not parent.is_dir():
        raise OutputError(f"cannot create the output bag '{path}': '{parent}' is a file")
    try:
        fd, probe = tempfile.mkstemp(prefix=".comanip-", dir=parent)
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        raise OutputError(f"cannot create the output bag '{path}': '{parent}' is not writable: "
                          f"{exc.strerror or exc}") from exc
    return path


def _absolute(topic: str) -> str:
    """A relative topic name as the node resolves it in the root namespace (bags store absolute ones)."""
    return topic if topic.startswith("/") else "/" + topic


def _topics(reader, config: PipelineConfig, need_description: bool, summary: AnalysisSummary) -> dict:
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


def _replay(reader, config: PipelineConfig, summary: AnalysisSummary, write_bag, jobs: int, progress: bool,
            feasible_every: int = 1) -> SampleRows:
    store = _typestore()
    types = MessageTypes.from_rosbags(store)
    pipeline = BalancePipeline(config, types)
    roles = _topics(reader, config, pipeline.robot is None, summary)
    connections = [c for c in reader.connections if c.topic in roles]
    decoder = JointStateDecoder(store)
    writer = OutputBag(write_bag, store, types, config) if write_bag is not None else None
    try:
        rows = SampleRows(feasible=config.feasible_set == "torque",
                          friction_every=feasible_every if config.feasible_set == "friction" else 0)
        return _replay_messages(reader, pipeline, roles, connections, decoder, store, config, summary, writer, jobs,
                                progress, rows)
    finally:
        if writer is not None:
            summary.output_bag = writer.close()


def _replay_messages(reader, pipeline, roles, connections, decoder, store, config, summary, writer, jobs,
                     progress, rows: SampleRows) -> SampleRows:
    if jobs > 1 and writer is not None:
        LOG.warning("--write-bag needs the messages of every cycle: analysing in one process")
        jobs = 1
    evaluator = BlockEvaluator(pipeline, rows, config, writer, workers=jobs - 1)  # jobs: processes in all
    if writer is None and sum(1 for topic_roles in roles.values() for role, _ in topic_roles if role == "joints") == 1:
        evaluator.joint_block = JointReadAhead(pipeline, decoder, evaluator)
    decoders = [decoder]
    handlers = {c.id: _handler(c, roles[c.topic], pipeline, store, decoders, evaluator, summary.undecodable)
                for c in connections}
    counts = dict.fromkeys(handlers, 0)
    read_ahead = evaluator.joint_block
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
                               f"{type(exc).__name__}: {_one_line(exc, Path(summary.bag))}") from exc
            count += 1
            if type(timestamp) is not int:  # an sqlite3 database can hold any value there
                raise BagError(f"bag '{summary.bag}' is corrupt: message {count} (on '{connection.topic}') has the "
                               f"timestamp {str(timestamp)[:40]!r}, not a whole number of nanoseconds")
            cid = connection.id
            counts[cid] += 1
            now = (timestamp - t0) * 1e-9
            if read_ahead is not None:
                read_ahead.before(now)
            handlers[cid](raw, now)
            if bar is not None and not count % 500:
                bar.update(500)
        evaluator.close()
    except BaseException:  # an error, Ctrl-C, SIGTERM: the workers are ended at once
        evaluator.shutdown(abort=True)
        raise
    finally:
        if bar is not None:
            bar.close()
        evaluator.shutdown()
    for topic, n in sorted(summary.undecodable.items()):
        summary.warn(f"topic '{topic}': {n} message(s) that cannot be decoded skipped (as if lost)")
    for c in connections:
        summary.messages[c.topic] += counts[c.id]
        if c.msgcount != counts[c.id]:
            cause = ("the bag may be corrupt or truncated (its reader stops quietly at a damaged chunk), or its "
                     "metadata wrong" if counts[c.id] < c.msgcount else "its metadata is wrong")
            summary.warn(f"topic '{c.topic}' ({c.msgtype}): the bag's metadata counts {c.msgcount} messages, "
                         f"{counts[c.id]} could be read: {cause}")
    if pipeline.totals["clock_jumps"]:  # (a bag's log time only goes back when its files repeat or overlap)
        summary.warn(f"the bag's log time jumped back {pipeline.totals['clock_jumps']} time(s), the last: "
                     f"{pipeline.last_clock_jump}; each reset the joint, contact and base states")
    rows.close()
    summary.robot = pipeline.robot.name if pipeline.robot is not None else ""
    summary.decoder_fallbacks = sum(d.fallbacks for d in decoders)
    summary.duration = (reader.end_time - t0) * 1e-9 if count else 0.0
    no_model = sum(1 for status in rows.status if status == "no_model")
    if no_model:
        summary.warn(f"{no_model} joint_states sample(s) without a usable robot model"
                     + (f": {pipeline.model_error}" if pipeline.robot is None else " (it came later)"))
    return rows


def _handler(connection, roles: list, pipeline: BalancePipeline, store, decoders: list, evaluator: "BlockEvaluator",
             undecodable: Counter):
    """The function that takes one raw message of ``connection`` and its time (s from the bag's
    start). ``decoders[0]`` decodes joint states; a decoder made here is appended. Several roles
    (contacts on one topic): the message is decoded once and given to each, in order."""
    if len(roles) == 1:
        return _role_handler(connection, roles[0], pipeline, store, decoders, evaluator, undecodable)
    if any(role != "contact" for role, _ in roles):  # one type per topic: only contacts can share one
        raise BagError(f"topic '{connection.topic}' has several roles: {roles}")
    decoders.append(ValueDecoder(store, connection.msgtype))
    decode, on_value = decoders[-1].decode, pipeline.on_contact_value
    frames = [arg for _, arg in roles]
    topic = connection.topic

    def on_contacts(raw, now: float) -> None:
        value = _decoded(decode, raw, topic, undecodable)
        if value is not None:
            for frame in frames:
                on_value(frame, value, now)

    return on_contacts


def _role_handler(connection, role: tuple, pipeline: BalancePipeline, store, decoders: list, evaluator,
                  undecodable: Counter):
    role, arg = role
    topic, msgtype = connection.topic, connection.msgtype
    if role == "joints" and evaluator.joint_block is not None:
        return evaluator.joint_block.add
    if role == "joints":
        decoder, rows, add = decoders[0], evaluator.rows, evaluator.add

        def on_joints(raw, now: float) -> None:
            taken = prepare_sample(pipeline, decoder, rows, raw, now)
            if taken is not None:
                add(*taken, now)

        return on_joints
    if role == "description":
        def on_description(raw, now: float) -> None:
            msg = _decoded(lambda r: store.deserialize_cdr(r, msgtype), raw, topic, undecodable)
            if msg is None:
                return
            if not getattr(pipeline, "model_from_parameters", False):  # the parameters' model stays
                evaluator.model_changes(now)
            try:  # the XML text itself, never a file name (the pipeline refuses anything else)
                pipeline.set_robot_description(msg.data, f"{topic} in the bag")
            except ComanipError as exc:
                LOG.warning("robot description at %.3f s refused: %s", now, exc)
            evaluator.model_changed()

        return on_description
    decoders.append(ValueDecoder(store, msgtype))
    decode = decoders[-1].decode
    if role == "contact":
        on_value = pipeline.on_contact_value

        def on_contact(raw, now: float) -> None:
            value = _decoded(decode, raw, topic, undecodable)
            if value is not None:
                on_value(arg, value, now)

        return on_contact
    on_values = pipeline.on_odometry_values if role == "odometry" else pipeline.on_imu_values

    def on_base(raw, now: float) -> None:
        values = _decoded(decode, raw, topic, undecodable)
        if values is not None:
            on_values(*values, now)

    return on_base


def _decoded(decode, raw, topic: str, undecodable: Counter):
    """The decoded message or values; None for a message that cannot be decoded, counted: it is
    skipped, as the node, which never receives it, would (the state in force stays)."""
    try:
        return decode(raw)
    except Exception:  # noqa: BLE001 - rosbags raises several kinds
        undecodable[topic] += 1
        return None


def _progress(reader, connections, enabled: bool):
    if not enabled:
        return None
    try:
        from tqdm import tqdm
    except ImportError:
        return None
    total = sum(c.msgcount for c in connections)
    return tqdm(total=total, unit="msg", file=sys.stderr, desc="analyzing", mininterval=0.5)


__all__ = ["AnalysisSummary", "BagError", "CSV_COLUMNS", "csv_columns", "OutputError", "analyze_bag", "check_new_bag",
           "prepare_output_dir", "stamp_text"]
