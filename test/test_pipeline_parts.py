"""The pipeline's parts used alone, each through its own narrow surface (no BalancePipeline):
the inputs up to a prepared state, one evaluation, the markers' schedule and the tally."""

import math

import numpy as np
import pytest

from comanip_ros import ManipulabilityAnalyzer
from comanip_ros.conversion.outputs import MARKER_NAMESPACES
from comanip_ros.core.robots import PRESETS
from comanip_ros.pipeline import PipelineConfig
from comanip_ros.pipeline.evaluation import CycleEvaluator
from comanip_ros.pipeline.inputs import Inputs
from comanip_ros.pipeline.markers import MarkerSchedule
from comanip_ros.pipeline.model import build_model
from comanip_ros.pipeline.model_state import LoadedModel
from comanip_ros.pipeline.window import CONTACT_UNKNOWN, Tally
from messages import T, joint_state_of

FEET = ("left_sole_link", "right_sole_link")


def _config(sources=("always", "always")) -> PipelineConfig:
    contact = {f: {"kind": "surface", "source": s} for f, s in zip(FEET, sources)}
    for f, s in zip(FEET, sources):
        if s != "always":
            contact[f]["topic"] = f"/{f}"
    return PipelineConfig.from_parameters({"contacts": list(FEET), "contact": contact})


@pytest.fixture(scope="module")
def talos():
    robot = PRESETS["talos"].load()
    return robot, PRESETS["talos"].standing_configuration(robot)


def _parts(talos, config):
    robot, _ = talos
    tally = Tally()
    inputs, evaluator = Inputs(config, tally), CycleEvaluator(config, T, tally)
    return tally, inputs, evaluator, LoadedModel(build_model(robot, config, "given model", ""))


def test_inputs_refuse_before_a_model_and_prepare_the_joint_state_after(talos):
    robot, q0 = talos
    tally, inputs, _, model = _parts(talos, _config())
    msg = joint_state_of(robot, q0, t=1.0)
    assert not inputs.take_joint_state(msg, 1.0)
    assert (tally.last_reason, tally.totals["rejected_no_model"], tally.window.joint_states) == ("no_model", 1, 1)
    assert inputs.prepare(1.0) is None and tally.totals["rejected_no_model"] == 2

    inputs.model = model
    assert inputs.take_joint_state(msg, 1.0)
    prepared = inputs.prepare(1.0)
    assert prepared is not None
    assert [c.frame for c in prepared.contacts] == list(FEET)
    np.testing.assert_allclose(prepared.q[7:], q0[7:], atol=1e-12)  # the joints as sent
    np.testing.assert_allclose(prepared.q[:7], prepared.base.pose)  # the base as the estimator says
    assert tally.window.joint_states == 2 and tally.totals["joint_states"] == 2


def test_a_silent_contact_source_makes_the_state_unknown_without_overwriting_the_messages_error(talos):
    robot, q0 = talos
    tally, inputs, _, model = _parts(talos, _config(("bool", "bool")))
    inputs.model = model
    inputs.on_contact_value("no_such_frame", True, 0.5)  # a message's error, kept for the contacts status
    assert inputs.take_joint_state(joint_state_of(robot, q0, t=1.0), 1.0)
    assert inputs.prepare(1.0) is None
    assert tally.last_reason == CONTACT_UNKNOWN and "left_sole_link" in tally.last_error
    assert "no_such_frame" in tally.window.last_error["contacts"]
    inputs.on_contact_value("left_sole_link", True, 1.1)
    inputs.on_contact_value("right_sole_link", False, 1.1)
    prepared = inputs.prepare(1.2)
    assert prepared is not None and [c.frame for c in prepared.contacts] == ["left_sole_link"]


def test_the_evaluator_gives_the_analyzers_ellipsoid_and_refuses_non_finite_results(talos):
    robot, q0 = talos
    tally, inputs, evaluator, model = _parts(talos, _config())
    inputs.model = evaluator.model = model
    assert inputs.take_joint_state(joint_state_of(robot, q0, t=1.0), 1.0)
    prepared = inputs.prepare(1.0)
    result = evaluator.evaluate(prepared, None, 1.0, messages=False)
    direct = ManipulabilityAnalyzer(robot).compute(prepared.q, prepared.v, contacts=prepared.contacts)
    np.testing.assert_allclose(result.ellipsoid.radii, direct.radii, rtol=1e-12)
    assert result.radii is None and tally.totals["evaluations"] == 1

    prepared = inputs.prepare(1.0)
    prepared.v[:] = 1e200  # finite, past the inputs' bound: the evaluation overflows
    assert evaluator.evaluate(prepared, None, 1.0) is None
    assert tally.last_reason == "nonfinite" and tally.window.nonfinite == 1 and tally.totals["evaluations"] == 1


def test_the_marker_schedule_shows_the_result_then_withdraws_it_once(talos):
    robot, q0 = talos
    config = _config()
    tally, inputs, evaluator, model = _parts(talos, config)
    inputs.model = evaluator.model = model
    inputs.take_joint_state(joint_state_of(robot, q0, t=1.0), 1.0)
    result = evaluator.evaluate(inputs.prepare(1.0), T.Time(sec=1, nanosec=0), 1.0)
    schedule = MarkerSchedule()
    assert schedule.marker_set(None, None, config, T, "base_link", 1.0) is None  # nothing shown, nothing to do
    shown = schedule.marker_set(result, None, config, T, "base_link", 1.0)
    assert shown.specs and all(s.action != 2 for s in shown.specs) and shown.stamp.sec == 1
    late = 1.0 + config.joint_timeout + 0.1
    withdrawn = schedule.marker_set(result, None, config, T, "base_link", late)
    assert sorted(s.ns for s in withdrawn.specs) == sorted(MARKER_NAMESPACES)
    assert {s.action for s in withdrawn.specs} == {2}  # DELETE
    assert schedule.marker_set(result, None, config, T, "base_link", late + 1.0) is None
    schedule.withdraw()  # time went back: the next sending withdraws, even with no result
    assert schedule.marker_set(None, None, config, T, "base_link", 0.0) is not None
    assert math.isinf(MarkerSchedule().mesh_sent)


@pytest.mark.parametrize("values, ok", [
    ([0.9e9] * 32, True),  # each within the bound, their length far beyond it: accepted
    ([-1e9, 1e9, 0.0], True),  # the bound itself
    ([1e9 * (1 + 1e-15), 0.0], False),
    ([1e300] * 4, False),  # huge: its squares overflow double precision
    ([0.0, math.inf], False), ([-math.inf], False), ([1.0, math.nan], False), ([], True),
])
def test_the_joint_values_bound_is_per_value_and_warns_of_nothing(values, ok, talos):
    """A JointState's positions and velocities are refused when one is past ``MAX_ABS`` or not finite,
    and only then, whatever their number (the merger's fast test, one ``math.hypot``, gives what the
    exact ``abs().max()`` gives, for values past its shortcut too), with no overflow warning."""
    import warnings

    from comanip_ros.pipeline.joints import MAX_ABS, JointStateError, JointStateMerger
    from messages import joint_state

    robot, _ = talos
    values = np.array(values, dtype=float)
    assert bool(np.abs(values).max(initial=0.0) <= MAX_ABS) is ok  # the exact test
    names = robot.joint_names[:len(values)]
    zeros = np.zeros(len(values))
    for position, velocity in ((values, zeros), (zeros, values)):
        merger = JointStateMerger(robot, timeout=1.0)
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            try:
                merger.update(joint_state(names, position, velocity), 0.0)
                accepted = True
            except JointStateError as exc:
                assert exc.reason in ("nan", "range")
                accepted = False
        assert accepted is ok


def test_a_cycles_numbers_in_the_output_frame_are_computed_once_for_every_output(talos, monkeypatch):
    """The messages, the node's bytes and the stamped metrics of one cycle read one computation of its
    output-frame numbers (the axes' quaternion, the centre, the CoM), equal to the direct one."""
    from comanip_ros.conversion import outputs as outputs_module
    from comanip_ros.conversion import values as values_module
    from comanip_ros.conversion.encode import CycleEncoder
    from comanip_ros.pipeline.cycle_metrics import cycle_metrics

    robot, q0 = talos
    config = _config()
    tally, inputs, evaluator, model = _parts(talos, config)
    inputs.model = evaluator.model = model
    calls = []
    real_frame, real_quaternion = outputs_module.output_frame, values_module.rotation_to_quaternion
    monkeypatch.setattr(outputs_module, "output_frame", lambda *a: calls.append("output_frame") or real_frame(*a))
    monkeypatch.setattr(values_module, "rotation_to_quaternion",
                        lambda *a: calls.append("quaternion") or real_quaternion(*a))
    from comanip_ros.conversion import encode as encode_module
    from comanip_ros.pipeline import evaluation as evaluation_module
    for module in (evaluation_module, encode_module):  # the modules that take the name in
        monkeypatch.setattr(module, "output_frame", outputs_module.output_frame, raising=False)
    inputs.take_joint_state(joint_state_of(robot, q0, t=1.0), 1.0)
    result = evaluator.evaluate(inputs.prepare(1.0), T.Time(sec=1, nanosec=0), 1.0)
    CycleEncoder(model.frame_id).cycle(result)
    cycle_metrics(result, config, model.frame_id)
    assert calls == ["output_frame"]
    assert result.com is result.com  # kept, not made again at each read
    e, R = result.ellipsoid, result.rotation
    radii, quaternion, center = real_frame(e, R)
    assert result.output == (radii, quaternion, center)
    np.testing.assert_array_equal(result.com, R.T @ e.com)
    assert [result.center.vector.x, result.center.vector.y, result.center.vector.z] == center


def test_cycle_messages_built_by_position_equal_those_built_by_keyword(talos):
    """rosbags' classes take the fields positionally (faster); a class whose fields are in another order,
    or that is no dataclass (rclpy's), gets them by keyword: the same messages either way."""
    import dataclasses

    from comanip_ros.conversion.messages import MessageTypes
    from messages import serialize

    robot, q0 = talos
    tally, inputs, evaluator, model = _parts(talos, _config())
    inputs.model = evaluator.model = model
    inputs.take_joint_state(joint_state_of(robot, q0, t=1.0), 1.0)
    assert T.positional
    by_position = evaluator.evaluate(inputs.prepare(1.0), T.Time(sec=1, nanosec=5), 1.0)
    keywords = MessageTypes(T.classes, T.float64s, T.uint8s, "rosbags")
    keywords.positional = False
    evaluator.types = keywords
    by_keyword = evaluator.evaluate(inputs.prepare(1.0), T.Time(sec=1, nanosec=5), 1.0)
    for name in ("radii", "axes", "center", "horizontal_area"):
        assert serialize(getattr(by_position, name)) == serialize(getattr(by_keyword, name))

    @dataclasses.dataclass
    class Swapped:  # a Vector3 whose fields come in another order
        z: float
        y: float
        x: float

    assert not MessageTypes({**T.classes, "Vector3": Swapped}, T.float64s, T.uint8s, "test").positional
    assert not MessageTypes({**T.classes, "Vector3": type("Vector3", (), {})}, T.float64s, T.uint8s, "test").positional


def _rotation(x, y, z, w) -> np.ndarray:
    """The rotation of the quaternion (x, y, z, w), normalised: the textbook formula."""
    n = math.sqrt(x * x + y * y + z * z + w * w)
    x, y, z, w = x / n, y / n, z / n, w / n
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


@pytest.mark.parametrize("source", ["imu", "odometry"])
def test_a_base_measurement_replaced_unread_builds_no_base_state(talos, monkeypatch, source):
    """IMU and odometry come at up to 1 kHz, the evaluations read the latest: a measurement's base state
    (its rotation matrix, pose and twist arrays) is made when it is first read, once, and is what the
    measurement says."""
    from comanip_ros.pipeline.base import BaseEstimator, BaseState

    made = []
    post_init = BaseState.__post_init__
    monkeypatch.setattr(BaseState, "__post_init__", lambda self: made.append(self.source) or post_init(self))
    robot, q = talos
    estimator = BaseEstimator(robot, source)
    for k in range(100):
        quaternion, omega = (0.01 * k, -0.02, 0.3, 2.0), (0.1, -0.2, 0.001 * k)
        if source == "imu":
            assert estimator.on_imu_values(quaternion, omega, 0.0, 0.001 * k)
        else:
            assert estimator.on_odometry_values(quaternion, (1.0, 2.0, 3.0, *omega), 0.001 * k)
    assert made == []
    states = [estimator.estimate(q, (), 0.1) for _ in range(3)]
    assert made == [source] and states[1] is states[0] and states[2] is states[0]
    state = states[0]
    assert state.source == source
    assert np.allclose(state.rotation, _rotation(*quaternion), atol=1e-15)
    assert np.allclose(state.pose, (0, 0, 0, *(np.array(quaternion) / np.linalg.norm(quaternion))), atol=1e-15)
    assert state.twist.tolist() == ([0.0, 0.0, 0.0] if source == "imu" else [1.0, 2.0, 3.0]) + list(omega)


@pytest.mark.parametrize("policy", ["hold", "release"])
def test_the_active_contacts_follow_the_force_hysteresis_and_hold_is_worked_out_once_a_switch(
        talos, monkeypatch, policy):
    """Two force sensors, forces crossing the thresholds both ways: the active set after each message
    is the hysteresis' (worked out here), stale sources released under ``release``; under ``hold``
    (it depends on the sources' states only) it is worked out again only after a switch, not at
    every joint_states sample."""
    from comanip_ros.pipeline.contacts import ContactMonitor

    config = PipelineConfig.from_parameters({
        "contacts": list(FEET), "stale_policy": policy,
        "contact": {f: {"kind": "surface", "source": "wrench", "topic": f"/{f}", "force_on": 50.0, "force_off": 20.0,
                        "timeout": 0.05} for f in FEET}})
    worked = []
    in_force = ContactMonitor._in_force
    monkeypatch.setattr(ContactMonitor, "_in_force", lambda self, s, now: worked.append(now) or in_force(self, s, now))
    monitor = ContactMonitor(config.contacts, policy)
    rng = np.random.default_rng(3)
    state, heard, switches, asked = dict.fromkeys(FEET, False), dict.fromkeys(FEET, -1.0), 0, 0
    t = 0.0
    for k in range(600):
        t += 0.001 if k % 100 else 0.2  # now and then a silence longer than the timeout
        frame = FEET[int(rng.integers(0, 2))]
        force = float(rng.choice([0.0, 10.0, 30.0, 60.0, 100.0])) * float(rng.choice([-1.0, 1.0]))
        monitor.on_force(frame, (0.0, 0.0, force), t)
        on = abs(force) > 50.0 if not state[frame] else not abs(force) < 20.0
        switches += on != state[frame]
        state[frame], heard[frame] = on, t
        for now in (t, t + 0.1):  # fresh, and (under release) stale
            expected = [f for f in FEET if state[f] and not (policy == "release" and now - heard[f] > 0.05)]
            assert [c.frame for c in monitor.active(now)] == expected
            asked += 1
    assert switches > 50
    assert len(worked) <= (2 * (switches + 1) if policy == "hold" else 2 * asked)
    assert policy == "release" or len(worked) < asked


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf, "past"])
def test_a_base_measurement_with_one_implausible_rate_is_refused_and_counted(talos, bad):
    """Each twist or angular-velocity component is checked (the bound itself is plausible): one NaN,
    infinite or past MAX_ABS anywhere refuses the message, counted; the measurement in force stays."""
    from comanip_ros.pipeline.base import BaseEstimator
    from comanip_ros.pipeline.joints import MAX_ABS

    robot, q = talos
    value = math.nextafter(MAX_ABS, math.inf) if bad == "past" else bad
    estimator = BaseEstimator(robot)
    level = (0.0, 0.0, 0.0, 1.0)
    assert estimator.on_imu_values(level, (MAX_ABS, -MAX_ABS, 0.0), 0.0, 0.0)
    assert estimator.on_odometry_values(level, (0.0,) * 5 + (-MAX_ABS,), 0.0)
    for k in range(6):
        rates = [0.5] * 6
        rates[k] = value
        assert not estimator.on_odometry_values(level, tuple(rates), 0.1)
        if k < 3:
            assert not estimator.on_imu_values(level, tuple(rates[:3]), 0.0, 0.1)
    assert estimator.rejected == 9
    assert estimator.estimate(q, (), 0.2).twist.tolist() == [0.0] * 5 + [-MAX_ABS]  # the odometry in force
