"""The output topics' table (comanip_ros/pipeline/outputs.py) and the one path to bytes
(comanip_ros/conversion/encode.py) that the node and the output bag share (issue 27).

The table is checked against the record (core/metrics.py) and against what the encoder writes (the
bytes read back with rosbags as the table's message type give the record's numbers); the output bag
against the table and the encoder (its connections are the table's, each message it holds is the
encoder's bytes for the same cycle); the diagnostics' encoder byte for byte against rosbags'
serialiser. (rclpy's: test_node_ros.py; the node's advertised topics: test_metrics_record_ros.py.)
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from messages import TYPESTORE, T, joint_state_of, odometry, serialize
from test_pipeline import talos_config

from comanip_ros.conversion.encode import CycleEncoder, diagnostic_array_bytes
from comanip_ros.core import metrics
from comanip_ros.core.feasible_set import FeasibleSet
from comanip_ros.pipeline import BalancePipeline
from comanip_ros.pipeline.outputs import (
    CYCLE_TOPICS,
    FEASIBLE_TOPICS,
    OUTPUT_TOPICS,
    Due,
    OutputSchedule,
    output_topics,
    period,
)

NON_METRIC = {"~/metrics": "comanip_ros/msg/BalanceMetrics", "~/markers": "visualization_msgs/msg/MarkerArray",
              "/diagnostics": "diagnostic_msgs/msg/DiagnosticArray"}


@pytest.mark.parametrize("feasible_set", list(FeasibleSet), ids=str)
def test_the_topics_of_a_set_are_the_records_and_the_markers_and_diagnostics(feasible_set):
    topics = {t.name: t.msgtype for t in output_topics(feasible_set)}
    assert set(topics) == set(metrics.topics(feasible_set)) | set(NON_METRIC)
    for name, msgtype in topics.items():
        assert msgtype == (NON_METRIC.get(name) or metrics.topic_types()[name]), name
    assert output_topics(feasible_set.value) == output_topics(feasible_set)
    assert [t.name for t in OUTPUT_TOPICS] == list(dict.fromkeys(t.name for t in OUTPUT_TOPICS))  # each once
    assert {t.name for t in FEASIBLE_TOPICS[feasible_set]} == set(metrics.topics(feasible_set)) - \
        set(metrics.topics(FeasibleSet.NONE))


def test_the_periods_and_the_schedule_follow_the_config():
    config = talos_config(feasible_set="friction", marker_rate=4.0, diagnostics_rate=0.5, feasible_rate=20.0)
    assert (period(Due.MARKERS, config), period(Due.DIAGNOSTICS, config), period(Due.FEASIBLE, config)) == \
        (0.25, 2.0, 0.05)
    with pytest.raises(ValueError, match="at no rate"):
        period(Due.CYCLE, config)
    schedule = OutputSchedule(config)
    due = [now for now in np.arange(0.0, 1.01, 0.05).round(2) if schedule.due(Due.MARKERS, now)]
    assert due == [0.0, 0.25, 0.5, 0.75, 1.0]
    assert [now for now in (0.0, 1.0, 2.0, 2.5) if schedule.due(Due.DIAGNOSTICS, now)] == [0.0, 2.0]


def _values(msg) -> list:
    """The numbers of a decoded output message (any of the table's types)."""
    if hasattr(msg, "vector"):
        return [msg.vector.x, msg.vector.y, msg.vector.z]
    if hasattr(msg, "pose"):
        p, o = msg.pose.position, msg.pose.orientation
        return [p.x, p.y, p.z, o.x, o.y, o.z, o.w]
    if hasattr(msg, "polygon"):
        return [c for p in msg.polygon.points for c in (p.x, p.y, p.z)]
    return [float(msg.data)]


def test_the_encoders_messages_are_the_tables_types_with_the_records_numbers(talos):
    """Each message the encoder writes, read back as the type the table gives its topic, carries the
    number the record says that topic carries (its order is the table's)."""
    from comanip_ros.pipeline.friction import friction_numbers

    robot, q0 = talos
    pipeline = BalancePipeline(talos_config(feasible_set="torque"), T)
    r = pipeline.on_joint_state(joint_state_of(robot, q0, t=3.25), now=0.0, messages=False)
    encoder = CycleEncoder(pipeline.frame_id)
    e, z = r.ellipsoid, r.ellipsoid.feasible
    got = {t.name: TYPESTORE.deserialize_cdr(raw, t.msgtype) for t, raw in zip(CYCLE_TOPICS, encoder.cycle(r))}
    np.testing.assert_allclose(_values(got["~/radii"]), e.radii, rtol=1e-12)
    np.testing.assert_allclose(_values(got["~/axes"])[:3], r.com, rtol=1e-12)
    np.testing.assert_allclose(_values(got["~/center"]), r.rotation.T @ e.center, rtol=1e-12)
    assert _values(got["~/horizontal_area"]) == [e.horizontal_area]
    assert got["~/radii"].header.stamp.sec == 3 and got["~/radii"].header.frame_id == pipeline.frame_id
    torque = {t.name: TYPESTORE.deserialize_cdr(raw, t.msgtype)
              for t, raw in zip(FEASIBLE_TOPICS[FeasibleSet.TORQUE], encoder.feasible(r, 0.003))}
    assert _values(torque["~/feasible/horizontal_area"]) == [z.horizontal.area]
    assert _values(torque["~/feasible/guaranteed_acceleration"]) == [z.horizontal.guaranteed_acceleration]
    assert len(torque["~/feasible/horizontal_polygon"].polygon.points) == len(z.horizontal.vertices)
    numbers = friction_numbers(e.friction)
    pipeline.set_friction(numbers, r)
    friction = {t.name: TYPESTORE.deserialize_cdr(raw, t.msgtype)
                for t, raw in zip(FEASIBLE_TOPICS[FeasibleSet.FRICTION], encoder.friction(numbers, 0.003))}
    assert _values(friction["~/feasible/horizontal_area"]) == [numbers.area]
    assert _values(friction["~/feasible/guaranteed_acceleration"]) == [numbers.guaranteed_acceleration]
    assert friction["~/feasible/friction_empty"].data is bool(numbers.empty)
    assert len(friction["~/feasible/horizontal_polygon"].polygon.points) == len(numbers.vertices)


def test_the_diagnostics_bytes_are_what_rosbags_serialises(talos):
    """Every level, non-ASCII text, an empty status list and values of every kind."""
    robot, q = talos
    for feasible_set in ("none", "friction"):
        pipeline = BalancePipeline(talos_config(feasible_set=feasible_set), T)
        pipeline.status_prefix = "r1/comanip_ü"
        for k in range(3):
            pipeline.on_joint_state(joint_state_of(robot, q, t=1.0 + k), now=0.6 * k)
            msg = pipeline.diagnostics(0.6 * k + 0.1)
            assert diagnostic_array_bytes(msg) == serialize(msg)
    levels = [T.DiagnosticStatus.OK, T.DiagnosticStatus.WARN, T.DiagnosticStatus.ERROR, T.DiagnosticStatus.STALE]
    statuses = [T.DiagnosticStatus(level=level, name="n" * k, message="ä" * k, hardware_id="h" * (3 - k),
                                   values=[T.KeyValue(key="k" * j, value="v" * (k + j)) for j in range(k)])
                for k, level in enumerate(levels)]
    for found in ([], statuses):
        msg = T.DiagnosticArray(header=T.Header(stamp=T.Time(sec=-1, nanosec=999_999_999), frame_id="abc"),
                                status=found)
        assert diagnostic_array_bytes(msg) == serialize(msg)


def _bag_messages(path) -> dict:
    from rosbags.rosbag2 import Reader

    found: dict = {}
    with Reader(path) as reader:
        connections = list(reader.connections)
        for connection, t, raw in reader.messages():
            found.setdefault(connection.topic, []).append((t, bytes(raw)))
    return {c.topic: c.msgtype for c in connections}, found


@pytest.mark.parametrize("feasible_set", ["none", "torque"])
def test_the_output_bag_holds_the_tables_topics_and_the_encoders_bytes(feasible_set, talos, tmp_path,
                                                                       rng):
    """The output bag's connections are the table's topics of its set (as the node ``comanip`` names
    them) with the table's types; each cycle's messages are the encoder's bytes of that cycle; the
    markers and diagnostics come at their rates."""
    from comanip_ros.bag.output_bag import OutputBag
    from comanip_ros.conversion.encode import marker_array_bytes

    robot, q0 = talos
    config = talos_config(odometry_topic="/odom", feasible_set=feasible_set, marker_rate=10.0, diagnostics_rate=2.0)
    pipeline = BalancePipeline(config, T)
    bag = OutputBag(tmp_path / "out", TYPESTORE, T, config)
    reference = BalancePipeline(config, T)  # the same inputs: its markers are the bag's
    encoder = CycleEncoder(pipeline.frame_id)
    expected: dict = {}
    next_markers = 0.0  # due at the first cycle, then a period (1 / marker_rate) after the last sending
    for k in range(60):
        now = 0.01 * k
        quat = pin.Quaternion(rng.normal(size=4)).normalized().coeffs()
        v = rng.normal(size=robot.nv)
        results = []
        for p in (pipeline, reference):
            p.on_odometry(odometry(quat), now=now)
            results.append(p.on_joint_state(joint_state_of(robot, q0, v=v, t=100.0 + now), now=now, messages=False))
        bag.write_cycle(pipeline, results[0], now)
        data = encoder.cycle(results[1])
        if feasible_set == "torque":
            data += encoder.feasible(results[1], config.marker_scale)
        topics = CYCLE_TOPICS + FEASIBLE_TOPICS[FeasibleSet(feasible_set)]
        for topic, raw in zip(topics, data):
            expected.setdefault(topic.resolved(), []).append(raw)
        if now >= next_markers:
            expected.setdefault("/comanip/markers", []).append(marker_array_bytes(reference.marker_set(now)))
            next_markers = now + 0.1
    bag.close()
    types, found = _bag_messages(tmp_path / "out")
    assert types == {t.resolved(): t.msgtype for t in output_topics(feasible_set)}
    for topic, raws in expected.items():
        assert [raw for _, raw in found[topic]] == raws, topic
    assert len(expected["/comanip/markers"]) == 6
    assert [t for t, _ in found["/diagnostics"]] == [500_000_001]  # at 0.5 s (the first, at 0, starts the window)
    assert [t for t, _ in found["/comanip/radii"]] == [int(round(0.01 * k * 1e9)) + 1 for k in range(60)]
