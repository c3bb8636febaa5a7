"""The stamped message of one cycle (issue 28): its bytes are rosbags' serialisation of the same message
(the definition registered from the package's own .msg), and its values are the cycle's, as the standard
topics and the balance status give them."""

import math

import numpy as np
import pytest
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from comanip_ros.conversion import MessageTypes
from comanip_ros.conversion.metrics_message import (
    FEASIBLE_SET_CODES,
    LEVELS,
    MSGTYPE,
    metrics_bytes,
    metrics_message,
    msg_definition,
)
from comanip_ros.conversion.outputs import output_frame
from comanip_ros.core.feasible_set import FeasibleSet
from comanip_ros.core.metrics import message_fields
from comanip_ros.core.robots import PRESETS
from comanip_ros.pipeline import BalancePipeline, PipelineConfig
from comanip_ros.pipeline.cycle_metrics import cycle_metrics
from comanip_ros.pipeline.friction import friction_numbers
from messages import joint_state_of

FEET = ("left_sole_link", "right_sole_link")


@pytest.fixture(scope="module")
def store():
    typestore = get_typestore(Stores.ROS2_JAZZY)
    typestore.register(get_types_from_msg(msg_definition(), MSGTYPE))
    return typestore


@pytest.fixture(scope="module")
def talos():
    robot = PRESETS["talos"].load()
    return robot, PRESETS["talos"].standing_configuration(robot)


def _cycle(robot, q, types, rng, **extra):
    params = {"contacts": list(FEET), "contact": {f: {"kind": "surface", "source": "always"} for f in FEET},
              "frame_id": "torso_2_link"}  # an output frame other than the base: every vector rotated
    params.update(extra)
    pipeline = BalancePipeline(PipelineConfig.from_parameters(params), types, robot=robot)
    v = np.zeros(robot.nv)
    v[6:] = rng.normal(scale=0.2, size=robot.nv - 6)
    result = pipeline.on_joint_state(joint_state_of(robot, q, v, t=12.5), now=1.0)
    assert result is not None, pipeline.last_reason
    return pipeline, result


def _roundtrip(store, fields):
    cls = store.types[MSGTYPE]
    data = metrics_bytes(fields)
    expected = store.serialize_cdr(metrics_message(cls, fields, MessageTypes.from_rosbags(store)), MSGTYPE)
    assert data == bytes(expected)  # byte for byte
    return store.deserialize_cdr(data, MSGTYPE)


@pytest.mark.parametrize("feasible_set", ["none", "torque", "friction"])
def test_the_bytes_are_rosbags_serialisation_and_the_values_the_cycles(store, talos, rng, feasible_set):
    robot, q = talos
    types = MessageTypes.from_rosbags(store)
    pipeline, result = _cycle(robot, q, types, rng, feasible_set=feasible_set)
    friction = None
    if feasible_set == "friction":
        friction = friction_numbers(result.ellipsoid.friction)
        pipeline.set_friction(friction, result)
    msg = _roundtrip(store, cycle_metrics(result, pipeline.config, pipeline.frame_id, friction=friction))

    assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (12, 500_000_000)
    assert msg.header.frame_id == "torso_2_link"
    radii, quaternion, center = output_frame(result.ellipsoid, result.rotation)  # what ~/radii, ~/axes carry
    np.testing.assert_array_equal(msg.radii, radii)
    assert (msg.axes.x, msg.axes.y, msg.axes.z, msg.axes.w) == tuple(quaternion)
    assert (msg.center.x, msg.center.y, msg.center.z) == tuple(center)
    assert (msg.com.x, msg.com.y, msg.com.z) == tuple(result.com)
    assert msg.horizontal_area == result.ellipsoid.horizontal_area
    assert list(msg.contacts) == list(FEET) and msg.base_orientation == result.base.source
    status = {s.name: s for s in pipeline.diagnostics(1.0).status}["comanip: balance"]
    assert msg.level == int(status.level)  # the balance status' level
    assert msg.feasible_set == FEASIBLE_SET_CODES[FeasibleSet(feasible_set)]
    if feasible_set == "torque":
        h = result.ellipsoid.feasible.horizontal
        assert msg.torque_horizontal_area == h.area and msg.s_in == result.ellipsoid.feasible.s_in
        np.testing.assert_array_equal([[p.x, p.y] for p in msg.torque_horizontal_polygon], h.vertices)
        assert msg.torque_volume == pytest.approx(result.ellipsoid.feasible.volume, rel=1e-12)
    else:
        assert math.isnan(msg.torque_horizontal_area) and not len(msg.torque_horizontal_polygon)
    if feasible_set == "friction":
        assert msg.friction_horizontal_area == friction.area and msg.friction_lp_count == friction.lp_count
        assert (msg.friction_stamp.sec, msg.friction_stamp.nanosec) == (12, 500_000_000)  # its own cycle's
        assert len(msg.friction_horizontal_polygon) == len(friction.vertices) and not msg.friction_empty
    else:
        assert math.isnan(msg.friction_horizontal_area) and msg.friction_stamp.sec == 0


def test_a_friction_set_not_yet_computed_is_nan_with_a_zero_stamp(store, talos, rng):
    robot, q = talos
    types = MessageTypes.from_rosbags(store)
    pipeline, result = _cycle(robot, q, types, rng, feasible_set="friction")
    msg = _roundtrip(store, cycle_metrics(result, pipeline.config, pipeline.frame_id))
    assert math.isnan(msg.friction_guaranteed_acceleration) and msg.friction_stamp.sec == 0
    assert msg.level == LEVELS["OK"]


def test_the_message_carries_every_metric_of_the_record(store):
    fields = store.fielddefs[MSGTYPE][1]
    names = {name for name, _ in fields}
    missing = [m for m in message_fields() if m not in names and m != "stamp"]  # (the header's)
    assert not missing, f"metrics the record gives the message that it lacks: {missing}"
