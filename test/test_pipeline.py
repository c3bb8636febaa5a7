"""The ROS-free pipeline on real ROS 2 Jazzy message classes (rosbags typestore)."""

import math
import re
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from comanip_ros import ManipulabilityAnalyzer
from comanip_ros.conversion.outputs import MARKER_NAMESPACES
from comanip_ros.core.robots import PRESETS
from comanip_ros.pipeline import BalancePipeline, ParameterError, PipelineConfig, load_parameter_file
from comanip_ros.exceptions import ModelError
from comanip_ros.pipeline.diagnostics import balance_level
from messages import T, boolean, imu, joint_state, joint_state_of, odometry, roundtrip, serialize, wrench

TALOS_URDF = "package://example-robot-data/robots/talos_data/robots/talos_reduced.urdf"
FEET = ("left_sole_link", "right_sole_link")


def talos_config(**extra):
    contacts = extra.pop("contacts", list(FEET))
    params = {"urdf_path": TALOS_URDF, "contacts": contacts,
              "contact": {f: {"kind": "surface", "source": "always"} for f in contacts if f}}
    params.update(extra)
    return PipelineConfig.from_parameters(params)


@pytest.fixture(scope="module")
def talos_pipeline_parts():
    robot = PRESETS["talos"].load()
    q = PRESETS["talos"].standing_configuration(robot)
    return robot, q


def _base_q(q, quat):
    q = q.copy()
    q[:3] = 0.0
    q[3:7] = quat
    return q


def test_outputs_equal_direct_core_evaluation_with_odometry(talos_pipeline_parts, rng):
    robot, q0 = talos_pipeline_parts
    pipeline = BalancePipeline(talos_config(odometry_topic="/odom"), T)
    quat = pin.Quaternion(pin.rpy.rpyToMatrix(0.1, -0.05, 0.7)).coeffs()
    q = _base_q(q0, quat)
    pipeline.on_odometry(odometry(quat, t=0.0), now=0.0)
    result = pipeline.on_joint_state(joint_state_of(robot, q, t=12.25), now=0.01)
    assert result is not None and result.base.source == "odometry"
    direct = ManipulabilityAnalyzer(robot, PRESETS["talos"].contacts).compute(q)
    np.testing.assert_allclose([result.radii.vector.x, result.radii.vector.y, result.radii.vector.z], direct.radii,
                               rtol=1e-12)
    assert result.horizontal_area.data == pytest.approx(direct.horizontal_area, rel=1e-12)
    R = direct.base_rotation
    c = result.center.vector
    np.testing.assert_allclose([c.x, c.y, c.z], R.T @ direct.center, rtol=1e-10, atol=1e-12)
    o = result.axes.pose.orientation
    axes_base = pin.Quaternion(o.w, o.x, o.y, o.z).matrix()
    assert math.isclose(o.x**2 + o.y**2 + o.z**2 + o.w**2, 1.0, rel_tol=1e-12)
    for i in range(3):  # the pose's x, y, z axes are the principal axes, largest first
        assert abs(axes_base[:, i] @ (R.T @ direct.axes[:, i])) == pytest.approx(1.0, abs=1e-9)
    p = result.axes.pose.position
    np.testing.assert_allclose([p.x, p.y, p.z], R.T @ (direct.com - q[:3]), atol=1e-12)
    # stamps and frames: the joint_states stamp, the base frame (URDF root link)
    for msg in (result.radii, result.axes, result.center):
        assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (12, 250000000)
        assert msg.header.frame_id == "base_link"
    # Every field given with its Jazzy type: they serialise and read back unchanged.
    back = roundtrip(result.radii)
    assert (back.vector.x, back.header.frame_id, back.header.stamp.nanosec) == \
        (result.radii.vector.x, "base_link", 250000000)
    assert roundtrip(result.axes).pose.orientation.w == result.axes.pose.orientation.w
    assert roundtrip(result.center).vector.z == result.center.vector.z
    assert roundtrip(result.horizontal_area).data == result.horizontal_area.data


def test_multiple_joint_state_streams_are_merged(talos_pipeline_parts):
    robot, q = talos_pipeline_parts
    pipeline = BalancePipeline(talos_config(), T)
    legs = [j.name for j in robot.joints if j.name.startswith("leg")]
    rest = [j.name for j in robot.joints if not j.name.startswith("leg")]
    assert pipeline.on_joint_state(joint_state_of(robot, q, only=legs), now=0.0) is None
    assert pipeline.window.rejected["missing"] == 1
    merged = pipeline.on_joint_state(joint_state_of(robot, q, only=rest), now=0.001)
    single = BalancePipeline(talos_config(), T).on_joint_state(joint_state_of(robot, q), now=0.0)
    assert merged is not None
    assert merged.horizontal_area.data == pytest.approx(single.horizontal_area.data, rel=1e-12)


@pytest.mark.parametrize("bad, reason", [
    ("nan", "nan"), ("inf_velocity", "nan"), ("short_position", "length"), ("long_velocity", "length"),
    ("duplicate", "duplicate"),
])
def test_bad_joint_states_are_rejected_and_counted(bad, reason, talos_pipeline_parts):
    robot, q = talos_pipeline_parts
    pipeline = BalancePipeline(talos_config(), T)
    good = joint_state_of(robot, q, v=np.zeros(robot.nv))
    assert pipeline.on_joint_state(good, now=0.0) is not None
    names, pos, vel = list(good.name), good.position.copy(), good.velocity.copy()
    if bad == "nan":
        pos[3] = np.nan
    elif bad == "inf_velocity":
        vel[5] = np.inf
    elif bad == "short_position":
        pos = pos[:-1]
    elif bad == "long_velocity":
        vel = np.append(vel, 0.0)
    elif bad == "duplicate":
        names[1] = names[0]
    assert pipeline.on_joint_state(joint_state(names, pos, vel), now=0.01) is None
    assert pipeline.window.rejected[reason] == 1
    assert names[0] in pipeline.last_error or "JointState" in pipeline.last_error
    # The node keeps serving: the previous state was untouched and the next good message evaluates.
    assert pipeline.on_joint_state(good, now=0.02) is not None
    status = {s.name: s for s in pipeline.diagnostics(0.03).status}
    assert status["comanip: joint_states"].level == T.DiagnosticStatus.WARN
    assert status["comanip: joint_states"].message.startswith("1 message(s) rejected")


def test_unknown_joints_ignored_with_one_warning(talos_pipeline_parts, logged):
    robot, q = talos_pipeline_parts
    pipeline = BalancePipeline(talos_config(), T)
    msg = joint_state_of(robot, q)
    msg = joint_state(list(msg.name) + ["hand_finger_7"], np.append(msg.position, 0.3))
    assert pipeline.on_joint_state(msg, now=0.0) is not None
    assert pipeline.on_joint_state(msg, now=0.01) is not None
    warnings = [r for r in logged if "hand_finger_7" in r.getMessage()]
    assert len(warnings) == 1


def test_stale_joints_skip_the_cycle(talos_pipeline_parts):
    robot, q = talos_pipeline_parts
    pipeline = BalancePipeline(talos_config(joint_timeout=0.1), T)
    legs = [j.name for j in robot.joints if j.name.startswith("leg")]
    pipeline.on_joint_state(joint_state_of(robot, q), now=0.0)
    assert pipeline.on_joint_state(joint_state_of(robot, q, only=legs), now=0.5) is None
    assert pipeline.window.rejected["stale"] == 1 and "arm_left_1_joint" in pipeline.last_error


def test_continuous_joints_map_angles_to_cos_sin():
    from test_model import MIXED

    urdf = MIXED.format(wheel_limit='<limit effort="3" velocity="1"/>', slide_effort="50")
    config = PipelineConfig.from_parameters({"robot_description": urdf, "floating_base": False})
    pipeline = BalancePipeline(config, T)
    result = pipeline.on_joint_state(joint_state(["arm_joint", "wheel_joint", "slide_joint"], [0.2, 2.5, 0.1]), 0.0)
    robot = pipeline.robot
    q = robot.neutral()
    q[robot.joint("wheel_joint").q_slice] = (math.cos(2.5), math.sin(2.5))
    q[robot.joint("slide_joint").idx_q] = 0.1
    q[robot.joint("arm_joint").idx_q] = 0.2
    direct = ManipulabilityAnalyzer(robot, (), "torque_limits").compute(q)
    assert result.horizontal_area.data == pytest.approx(direct.horizontal_area, rel=1e-12)


def test_wrench_contacts_hysteresis_timeout_and_policies(talos_pipeline_parts):
    robot, q = talos_pipeline_parts
    contact = {f: {"kind": "surface", "source": "wrench", "topic": f"/{f}_ft", "force_on": 60.0, "force_off": 30.0,
                   "timeout": 0.2} for f in FEET}
    for policy in ("hold", "release"):
        pipeline = BalancePipeline(PipelineConfig.from_parameters(
            {"urdf_path": TALOS_URDF, "contacts": list(FEET), "contact": contact, "stale_policy": policy}), T)
        left = FEET[0]
        states = []
        for t, fz in enumerate([0.0, 50.0, 70.0, 45.0, 35.0, 25.0, 40.0, 61.0]):
            pipeline.on_contact(left, wrench(-fz), now=0.01 * t)  # sign does not matter: |normal force|
            states.append(left in {c.frame for c in pipeline.monitor.active(0.01 * t)})
        assert states == [False, False, True, True, True, False, False, True]
        # no message for longer than the timeout: stale
        assert pipeline.monitor.sources[left].state(0.5) == "stale"
        active = {c.frame for c in pipeline.monitor.active(0.5)}
        assert (left in active) == (policy == "hold")
        assert pipeline.monitor.sources[FEET[1]].state(0.5) == "absent" and FEET[1] not in active
        pipeline.on_joint_state(joint_state_of(robot, q), now=0.5)
        status = {s.name: s for s in pipeline.diagnostics(0.5).status}
        assert status["comanip: contacts"].level == T.DiagnosticStatus.WARN
        message = status["comanip: contacts"].message
        assert message.startswith(f"no message yet from {FEET[1]}: contact state unknown, 1 joint_states sample(s) "
                                  f"not evaluated; stale or absent: {left}, {FEET[1]} ({policy}); "), message
        pipeline.on_contact(left, wrench(float("nan")), now=0.6)
        assert pipeline.window.rejected["contact"] == 1


def test_contact_switching_changes_the_ellipsoid(talos_pipeline_parts):
    robot, q = talos_pipeline_parts
    contact = {f: {"kind": "surface", "source": "bool", "topic": f"/{f}"} for f in FEET}
    pipeline = BalancePipeline(PipelineConfig.from_parameters(
        {"urdf_path": TALOS_URDF, "contacts": list(FEET), "contact": contact, "base_orientation": "level"}), T)
    pipeline.on_contact(FEET[0], boolean(True), 0.0)
    pipeline.on_contact(FEET[1], boolean(True), 0.0)
    double = pipeline.on_joint_state(joint_state_of(robot, q), 0.01)
    pipeline.on_contact(FEET[1], boolean(False), 0.02)
    single = pipeline.on_joint_state(joint_state_of(robot, q), 0.03)
    assert double.contacts != single.contacts and len(single.contacts) == 1
    qq = _base_q(q, (0, 0, 0, 1))
    for result, contacts in ((double, PRESETS["talos"].contacts), (single, PRESETS["talos"].contacts[:1])):
        direct = ManipulabilityAnalyzer(robot, contacts).compute(qq)
        assert result.horizontal_area.data == pytest.approx(direct.horizontal_area, rel=1e-12)


def _tilted_stance(robot, q, contacts, R):
    """The posture q with the whole robot rotated by R (so its contacts are tilted by R)."""
    q = q.copy()
    base = pin.XYZQUATToSE3(q[:7])
    q[:7] = pin.SE3ToXYZQUAT(pin.SE3(R, np.zeros(3)) * base)
    return q


def test_base_orientation_from_a_flat_foot(talos_pipeline_parts, rng):
    """A posture whose left sole is exactly level (the robot rotated to make it so): the estimate
    levels the foot, so the area equals the truth (which does not depend on yaw)."""
    from comanip_ros.pipeline.base import _rotation_onto_z

    robot, q_stand = talos_pipeline_parts
    q = q_stand.copy()
    q[7:] += rng.uniform(-0.1, 0.1, robot.nq - 7)
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, q)
    q_true = _tilted_stance(robot, q, (), _rotation_onto_z(data.oMf[robot.frame_id(FEET[0])].rotation[:, 2]))
    pin.framesForwardKinematics(robot.model, data, q_true)
    assert data.oMf[robot.frame_id(FEET[0])].rotation[2, 2] == pytest.approx(1.0, abs=1e-12)  # the truth: level
    assert abs(pin.Quaternion(q_true[3:7]).matrix()[2, 2] - 1.0) > 1e-4  # and the base is not
    pipeline = BalancePipeline(talos_config(contacts=[FEET[0]]), T)
    result = pipeline.on_joint_state(joint_state_of(robot, q_true), 0.0)
    assert result.base.source == "contacts" and "flat foot left_sole_link" in result.base.detail
    truth = ManipulabilityAnalyzer(robot, PRESETS["talos"].contacts[:1]).compute(q_true)
    assert result.horizontal_area.data == pytest.approx(truth.horizontal_area, rel=1e-9)
    level = ManipulabilityAnalyzer(robot, PRESETS["talos"].contacts[:1]).compute(_base_q(q_true, (0, 0, 0, 1)))
    assert abs(level.horizontal_area - truth.horizontal_area) > 1e-6 * truth.horizontal_area  # tilt matters


def test_base_orientation_from_point_contacts_plane(robots, rng):
    robot = robots["go2"]
    preset = PRESETS["go2"]
    q = preset.standing_configuration(robot)
    q[7:] += rng.uniform(-0.15, 0.15, robot.nq - 7)  # an uneven stance: the base is tilted over its feet
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, q)
    feet = np.array([data.oMf[robot.frame_id(c.frame)].translation for c in preset.contacts])
    # Rotate the robot so that its four feet lie (in least squares) on a horizontal plane.
    centroid = feet.mean(axis=0)
    normal = np.linalg.svd(feet - centroid)[2][2]
    normal = normal if normal[2] > 0 else -normal
    from comanip_ros.pipeline.base import _rotation_onto_z

    q_true = _tilted_stance(robot, q, preset.contacts, _rotation_onto_z(normal))
    config = PipelineConfig.from_parameters({
        "urdf_path": "package://example-robot-data/robots/go2_description/urdf/go2.urdf",
        "contacts": [c.frame for c in preset.contacts]})
    pipeline = BalancePipeline(config, T)
    result = pipeline.on_joint_state(joint_state_of(robot, q_true), 0.0)
    assert result.base.source == "contacts" and "plane of 4 point contacts" in result.base.detail
    truth = ManipulabilityAnalyzer(robot, preset.contacts).compute(q_true)
    assert result.horizontal_area.data == pytest.approx(truth.horizontal_area, rel=1e-9)


def test_imu_and_fallbacks(talos_pipeline_parts):
    robot, q = talos_pipeline_parts
    quat = pin.Quaternion(pin.rpy.rpyToMatrix(0.2, 0.0, 0.0)).coeffs()
    pipeline = BalancePipeline(talos_config(imu_topic="/imu", base_timeout=0.1), T)
    pipeline.on_imu(imu(quat, omega=(0.1, 0, 0)), now=0.0)
    r = pipeline.on_joint_state(joint_state_of(robot, q), now=0.05)
    assert r.base.source == "imu" and np.allclose(r.base.quaternion, quat)
    r = pipeline.on_joint_state(joint_state_of(robot, q), now=0.5)  # IMU stale: contacts
    assert r.base.source == "contacts"
    pipeline.on_imu(imu(quat, has_orientation=False), now=0.6)
    assert pipeline.window.rejected["base"] == 1
    status = {s.name: s for s in pipeline.diagnostics(0.7).status}
    assert status["comanip: base orientation"].message.startswith("contacts")
    level_only = BalancePipeline(talos_config(contacts=[""], base_orientation="auto"), T)
    r = level_only.on_joint_state(joint_state_of(robot, q), 0.0)
    assert r.base.source == "level"
    status = {s.name: s for s in level_only.diagnostics(0.1).status}
    assert status["comanip: base orientation"].level == T.DiagnosticStatus.WARN


def test_markers_match_the_ellipsoid(talos_pipeline_parts):
    robot, q = talos_pipeline_parts
    pipeline = BalancePipeline(talos_config(marker_scale=0.004), T)
    assert pipeline.markers(0.0) is None  # nothing yet, nothing to delete
    result = pipeline.on_joint_state(joint_state_of(robot, q, t=3.0), 3.0)
    markers = pipeline.markers(3.01).markers
    assert [m.ns for m in markers] == list(MARKER_NAMESPACES) and all(m.id == 0 for m in markers)
    sphere = markers[0]
    assert sphere.type == T.Marker.SPHERE and sphere.header.frame_id == "base_link"
    np.testing.assert_allclose([sphere.scale.x, sphere.scale.y, sphere.scale.z],
                               2 * 0.004 * result.ellipsoid.radii, rtol=1e-12)
    o = sphere.pose.orientation
    assert o.x**2 + o.y**2 + o.z**2 + o.w**2 == pytest.approx(1.0, abs=1e-12)
    R_marker = pin.Quaternion(o.w, o.x, o.y, o.z).matrix()
    np.testing.assert_allclose(R_marker @ np.diag(result.ellipsoid.radii**2) @ R_marker.T,
                               result.rotation.T @ result.ellipsoid.matrix @ result.rotation, rtol=1e-9, atol=1e-6)
    ring = markers[2]
    up = result.rotation.T @ np.array([0, 0, 1.0])
    heights = [np.array([p.x, p.y, p.z]) @ up for p in ring.points]
    assert np.ptp(heights) < 1e-12  # drawn in the horizontal plane
    assert "area" in markers[4].text
    for m in markers:
        serialize(m)
    # No evaluation for longer than joint_timeout: the markers are deleted, once.
    deleted = pipeline.markers(10.0).markers
    assert [m.action for m in deleted] == [T.Marker.DELETE] * 5
    assert pipeline.markers(10.1) is None


@pytest.mark.parametrize("area, warn, error, level", [
    (100.0, 200.0, 50.0, "WARN"), (40.0, 200.0, 50.0, "ERROR"), (300.0, 200.0, 50.0, "OK"), (1.0, 0.0, 0.0, "OK")])
def test_balance_levels(area, warn, error, level):
    assert balance_level(area, warn, error) == level


def test_balance_diagnostics_and_runtime_parameters(talos_pipeline_parts):
    robot, q = talos_pipeline_parts
    pipeline = BalancePipeline(talos_config(area_warn=1e9, area_error=1.0), T)
    pipeline.on_joint_state(joint_state_of(robot, q), 0.0)
    array_msg = pipeline.diagnostics(0.5)
    serialize(array_msg)
    status = {s.name: s for s in array_msg.status}
    assert status["comanip: balance"].level == T.DiagnosticStatus.WARN
    assert status["comanip: evaluation"].level == T.DiagnosticStatus.OK
    values = {kv.key: kv.value for kv in status["comanip: evaluation"].values}
    assert float(values["mean time (us)"]) > 0
    pipeline.set_parameters({"area_error": 1e8})
    pipeline.on_joint_state(joint_state_of(robot, q), 0.6)
    assert {s.name: s for s in pipeline.diagnostics(0.7).status}["comanip: balance"].level == T.DiagnosticStatus.ERROR
    before = pipeline.on_joint_state(joint_state_of(robot, q), 0.8).horizontal_area.data
    with pytest.raises(ParameterError, match="weighting: must be one of"):
        pipeline.set_parameters({"weighting": "fastest"})
    with pytest.raises(ParameterError, match="cannot be changed at run time"):
        pipeline.set_parameters({"urdf_path": "/tmp/other.urdf"})
    with pytest.raises(ParameterError, match="must not exceed"):
        pipeline.set_parameters({"area_error": 2e9})
    with pytest.raises(Exception, match="72 values|32 values"):
        pipeline.set_parameters({"weighting": "diagonal", "weights": [1.0, 2.0]})
    assert pipeline.config.weighting == "torque_limits"
    assert pipeline.on_joint_state(joint_state_of(robot, q), 0.9).horizontal_area.data == pytest.approx(before)
    pipeline.set_parameters({"weighting": "identity"})
    after = pipeline.on_joint_state(joint_state_of(robot, q), 1.0).horizontal_area.data
    assert after != pytest.approx(before)


def test_the_feasible_set_is_a_feasible_set_enum_and_compared_as_one(talos_pipeline_parts):
    """PipelineConfig.feasible_set holds a FeasibleSet (equal to the parameter's text), from the
    parameters and after a run-time change; pipeline/, ros/, bag/ and study/ compare no string for the kind."""
    from comanip_ros.core.feasible_set import FeasibleSet
    config = talos_config(feasible_set="torque")
    assert config.feasible_set is FeasibleSet.TORQUE and config.feasible_set == "torque"
    assert talos_config().feasible_set is FeasibleSet.NONE
    pipeline = BalancePipeline(config, T)
    pipeline.set_parameters({"feasible_set": "friction"})
    assert pipeline.config.feasible_set is FeasibleSet.FRICTION and str(pipeline.config.feasible_set) == "friction"
    assert not feasible_set_string_compares(("pipeline", "ros", "bag", "study"), NOT_YET_ENUM), \
        "the feasible set's kind compared as a string:\n" + "\n".join(
            feasible_set_string_compares(("pipeline", "ros", "bag", "study"), NOT_YET_ENUM))


#: Modules that still compare the feasible set's text (it equals the enum): another engineer's, to move
#: (bag/output_bag.py: the output bag's topics, with issue 27's encoders).
NOT_YET_ENUM = {"bag/output_bag.py"}
_COMPARE = re.compile(r"""(==|!=|\bin)\s*\(?\s*["'](none|torque|friction)["']|["'](none|torque|friction)["']\s*(==|!=)""")


def feasible_set_string_compares(parts, skip=frozenset()) -> list:
    """The lines of comanip_ros/<part>/*.py that compare the feasible set's kind as a string
    (``== "torque"``, ``in ("torque", "friction")``, ``"friction" != ...``)."""
    root = Path(__file__).resolve().parents[1] / "comanip_ros"
    return [f"{path.relative_to(root)}:{n}: {line.strip()}" for part in parts
            for path in sorted((root / part).glob("*.py")) if str(path.relative_to(root)) not in skip
            for n, line in enumerate(path.read_text().splitlines(), 1) if _COMPARE.search(line)]


def test_the_string_compare_check_finds_each_form():
    lines = ['if config.feasible_set == "torque":', "if s.feasible_set in ('torque', 'friction'):",
             'ok = "friction" != kind', 'weighting = "torque_limits"', 'key = "friction"']
    assert [bool(_COMPARE.search(line)) for line in lines] == [True, True, True, False, False]


#: The private names of others that pipeline/ and ros/ read, each for a reason written where it is
#: read: rclpy's C extension (ros/inputs.py, ros/node.py; test_node_rclpy_private.py checks it),
#: rclpy's record of undeclared overrides, the stdlib's resource tracker (ros/children.py).
ALLOWED_PRIVATE_READS = {("ros/children.py", "resource_tracker._resource_tracker"),
                         ("ros/children.py", "getattr(resource_tracker._resource_tracker, '_pid')"),
                         ("ros/children.py", "getattr(resource_tracker._resource_tracker, '_stop')"),
                         ("ros/node.py", "getattr(self, '_parameter_overrides')")}


def test_no_module_of_pipeline_or_ros_reads_another_objects_private_attributes():
    """Only an object's own methods touch its ``_names`` (``self._x``): the modules of pipeline/
    and ros/ (and the node benchmarks, which share functions) talk to each other, and to their
    libraries, through public names, but for the few listed with their reasons."""
    import ast
    from pathlib import Path

    root = Path(__file__).resolve().parents[1] / "comanip_ros"
    sources = [path for part in ("pipeline", "ros") for path in sorted((root / part).glob("*.py"))]
    sources += [root.parent / "benchmarks" / f for f in ("bench_node.py", "soak_node.py")]  # (soak_node uses bench_node)
    found = set()
    for path in sources:
        name = f"{path.parent.name}/{path.name}"
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Attribute) and node.attr.startswith("_") and not node.attr.startswith("__") \
                    and not (isinstance(node.value, ast.Name) and node.value.id in ("self", "cls")):
                found.add((name, ast.unparse(node)))
            elif isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id == "getattr" \
                    and len(node.args) >= 2 and isinstance(node.args[1], ast.Constant) \
                    and str(node.args[1].value).startswith("_") and not str(node.args[1].value).startswith("__"):
                found.add((name, f"getattr({ast.unparse(node.args[0])}, {node.args[1].value!r})"))
    assert found - ALLOWED_PRIVATE_READS == set(), sorted(found - ALLOWED_PRIVATE_READS)


def test_max_rate_caps_evaluations(talos_pipeline_parts):
    robot, q = talos_pipeline_parts
    pipeline = BalancePipeline(talos_config(max_rate=100.0), T)
    results = [pipeline.on_joint_state(joint_state_of(robot, q), now=0.001 * k) for k in range(50)]
    assert sum(r is not None for r in results) == 5
    assert pipeline.window.rate_skipped == 45


def test_new_robot_description_rebuilds_the_model(talos_pipeline_parts):
    robot, q = talos_pipeline_parts
    params = {"contacts": list(FEET), "contact": {f: {"kind": "surface", "source": "always"} for f in FEET}}
    pipeline = BalancePipeline(PipelineConfig.from_parameters(params), T)  # the model comes from the topic
    xml = PRESETS["talos"].urdf_path().read_text()
    assert pipeline.set_robot_description(xml, "topic /robot_description")
    first = pipeline.on_joint_state(joint_state_of(robot, q), 0.0).horizontal_area.data
    assert pipeline.set_robot_description(xml.replace('effort="160"', 'effort="320"'), "topic /robot_description")
    second = pipeline.on_joint_state(joint_state_of(robot, q), 0.1).horizontal_area.data
    assert second > first
    with pytest.raises(Exception):
        pipeline.set_robot_description("<robot name='broken'>", "bad topic message")
    assert "bad topic message" in pipeline.model_error
    # The previous model still serves.
    assert pipeline.on_joint_state(joint_state_of(robot, q), 0.2).horizontal_area.data == pytest.approx(second)


def test_the_model_state_is_no_model_or_one_loaded_model_switched_whole(talos_pipeline_parts):
    """``pipeline.model`` is NoModel until a description comes, then a LoadedModel whose parts
    (robot, analyzer, merger, base, URDF) are switched together; a refused description keeps it;
    the parts are read-only views of it."""
    from comanip_ros.pipeline.model_state import LoadedModel, NoModel
    robot, q = talos_pipeline_parts
    params = {"contacts": list(FEET), "contact": {f: {"kind": "surface", "source": "always"} for f in FEET}}
    pipeline = BalancePipeline(PipelineConfig.from_parameters(params), T)
    assert isinstance(pipeline.model, NoModel) and not pipeline.model.loaded
    assert pipeline.robot is None and pipeline.urdf_text == "" and pipeline.frame_id == ""
    xml = PRESETS["talos"].urdf_path().read_text()
    pipeline.set_robot_description(xml, "topic /robot_description")
    first = pipeline.model
    assert isinstance(first, LoadedModel) and first.loaded and first.text == xml
    assert (pipeline.robot, pipeline.analyzer, pipeline.merger, pipeline.base) == \
        (first.robot, first.analyzer, first.merger, first.base)
    assert pipeline.analyzer.robot is pipeline.robot and pipeline.model_source == "topic /robot_description"
    with pytest.raises(Exception):
        pipeline.set_robot_description("<robot name='broken'>", "bad topic message")
    assert pipeline.model is first
    stronger = xml.replace('effort="160"', 'effort="320"')
    pipeline.set_robot_description(stronger, "topic /robot_description")
    assert pipeline.model is not first and pipeline.urdf_text == stronger
    assert pipeline.analyzer is not first.analyzer and pipeline.merger is not first.merger
    for name in ("robot", "analyzer", "merger", "base", "frame_id", "urdf_text", "model_source"):
        with pytest.raises(AttributeError):
            setattr(pipeline, name, None)


@pytest.mark.parametrize("given", ["urdf_path", "robot_description"])
def test_a_configured_model_takes_precedence_over_the_topic(given, talos_pipeline_parts):
    robot, q = talos_pipeline_parts
    xml = PRESETS["talos"].urdf_path().read_text()
    config = talos_config(**({"urdf_path": ""} if given == "robot_description" else {}),
                          **({"robot_description": xml} if given == "robot_description" else {}))
    pipeline = BalancePipeline(config, T)
    first = pipeline.on_joint_state(joint_state_of(robot, q), 0.0).horizontal_area.data
    stronger = xml.replace('effort="160"', 'effort="320"')
    assert pipeline.set_robot_description(stronger, "topic /robot_description") is False
    assert pipeline.on_joint_state(joint_state_of(robot, q), 0.1).horizontal_area.data == first
    model = {s.name: s for s in pipeline.diagnostics(1.0).status}["comanip: model"]
    assert model.level == T.DiagnosticStatus.OK
    assert {kv.key: kv.value for kv in model.values}["topic descriptions ignored"] == "1"


@pytest.mark.parametrize("text", ["/etc/passwd", "  /etc/hostname", "\ufeffrelative/path.urdf", "robot", ""])
def test_a_description_from_a_topic_is_xml_or_refused_never_a_file(text, tmp_path):
    secret = tmp_path / "secret.urdf"
    secret.write_text("<robot name='secret'>TOP SECRET " + "x" * 500 + "</robot>")
    pipeline = BalancePipeline(PipelineConfig.from_parameters({}), T)
    for candidate in (text, str(secret)):
        with pytest.raises(ModelError, match="not URDF XML") as info:
            pipeline.set_robot_description(candidate, "topic /robot_description")
        assert "TOP SECRET" not in str(info.value) and "root:" not in str(info.value)
        assert len(str(info.value)) < 200
        status = {s.name: s for s in pipeline.diagnostics(1.0).status}["comanip: model"]
        assert "TOP SECRET" not in status.message and "root:" not in status.message
    assert pipeline.robot is None


def test_refused_descriptions_quote_a_short_excerpt_only():
    pipeline = BalancePipeline(PipelineConfig.from_parameters({}), T)
    huge = "<robot name='x'><link name='a'/>" + "<!-- SECRET -->" * 100_000 + "<joint"
    with pytest.raises(ModelError) as info:
        pipeline.set_robot_description(huge, "topic /robot_description")
    assert len(str(info.value)) <= 400 and "\n" not in str(info.value)
    assert len(pipeline.model_error) <= 400


def test_pipeline_without_a_model_reports_and_rejects(talos_pipeline_parts):
    robot, q = talos_pipeline_parts
    pipeline = BalancePipeline(PipelineConfig.from_parameters({}), T)
    assert pipeline.on_joint_state(joint_state_of(robot, q), 0.0) is None
    status = {s.name: s for s in pipeline.diagnostics(1.0).status}
    assert status["comanip: model"].level == T.DiagnosticStatus.ERROR


def test_model_errors_name_the_culprit():
    with pytest.raises(Exception, match="contact frame 'left_foot' is not in the model"):
        BalancePipeline(PipelineConfig.from_parameters({"urdf_path": TALOS_URDF, "contacts": ["left_foot"]}), T)
    with pytest.raises(Exception, match="effort limit"):
        xml = PRESETS["talos"].urdf_path().read_text().replace('effort="300"', 'effort="0"')
        BalancePipeline(PipelineConfig.from_parameters({"robot_description": xml}), T)
    with pytest.raises(Exception, match="unknown joint 'knee'"):
        BalancePipeline(PipelineConfig.from_parameters({"urdf_path": TALOS_URDF, "passive_joints": ["knee"]}), T)


@pytest.mark.parametrize("params, message", [
    ({"weighting": "torque"}, "weighting: must be one of"),
    ({"max_rate": -1.0}, r"max_rate: must be within \[0, 10000\]"),
    ({"marker_rate": 0.0}, r"marker_rate: must be within \[0.01, 100\]"),
    ({"marker_rate": 1.0e-12}, "marker_rate: must be within"),
    ({"diagnostics_rate": 1.0e-11}, "diagnostics_rate: must be within"),
    ({"marker_rate": 1.0e+12}, "marker_rate: must be within"),
    ({"diagnostics_rate": 1.0e+12}, "diagnostics_rate: must be within"),
    ({"marker_scale": 1.0e+308}, "marker_scale: must be within"),
    ({"weighting": "diagonal", "weights": [1.0e-308]}, r"weights: every value must be within \[1e-09, 1e\+09\]"),
    ({"joint_weights": [1.0e-308]}, "joint_weights: every value must be within"),
    ({"joint_weights": [1.0e+308]}, "joint_weights: every value must be within"),
    ({"joint_weights": [float("nan")]}, "joint_weights: every value must be within"),
    ({"joint_timeout": 1e300}, "joint_timeout: must be within"),
    ({"contacts": ["l"], "contact": {"l": {"timeout": 0.0}}}, "contact.l.timeout: must be within"),
    ({"floating_base": "yes"}, "floating_base: expected true or false"),
    ({"frobnicate": 1}, "unknown parameter"),
    ({"contacts": ["l"], "contact": {"l": {"source": "wrench"}}}, "contact.l.topic"),
    ({"contacts": ["l"], "contact": {"l": {"kind": "line"}}}, "contact.l.kind"),
    ({"contacts": ["l"], "contact": {"l": {"force_on": 10.0, "force_off": 20.0}}}, "force_off"),
    ({"contacts": ["l", "l"]}, "listed twice: 'l'"),
    ({"contacts": ["foot|1"]}, "must not contain '\\|'"),
    ({"joint_states_topics": ["/legs", "/arms", "/legs"]}, "joint_states_topics: a topic is listed twice: '/legs'"),
    ({"base_orientation": "odometry"}, "odometry_topic is empty"),
    ({"effort_limit_joints": ["a", "b"], "effort_limit_values": [1.0]}, "1 values for 2"),
    ({"area_warn": 10.0, "area_error": 20.0}, "must not exceed"),
])
def test_bad_parameters_are_refused_with_the_name(params, message):
    with pytest.raises(ParameterError, match=message):
        PipelineConfig.from_parameters(params)


def test_shipped_parameter_files_are_valid():
    from pathlib import Path

    for path in sorted(Path(__file__).parents[1].joinpath("config").glob("*.yaml")):
        if path.name == "diagnostic_aggregator.yaml":  # diagnostic_aggregator's analyzers, not the node's
            continue
        config = PipelineConfig.from_parameters(load_parameter_file(path))
        if config.urdf_path:
            pipeline = BalancePipeline(config, T)
            assert pipeline.robot is not None and pipeline.frame_id


def test_default_yaml_documents_every_parameter():
    """config/default.yaml says it documents every parameter: each one is set there (the contact ones
    in its commented example), with the schema's default."""
    from pathlib import Path

    import yaml

    from comanip_ros.pipeline.config import CONTACT_PARAMS, PARAMS

    path = Path(__file__).parents[1] / "config" / "default.yaml"
    params = load_parameter_file(path)
    for p in PARAMS:
        assert p.name in params, p.name
        value = params[p.name]
        assert value == p.default or (value in ([""], [0.0]) and p.default in ([""], [0.0])), p.name
    lines = path.read_text().splitlines()
    start = next(i for i, line in enumerate(lines) if line.strip() == "# contact:")
    block = []
    for line in lines[start:]:
        if not line.startswith("    # ") or line.startswith("    # ---"):
            break
        block.append(line[len("    # "):])
    example = yaml.safe_load("\n".join(block))
    documented = set(next(iter(example["contact"].values())))
    assert documented == {p.name for p in CONTACT_PARAMS}, documented ^ {p.name for p in CONTACT_PARAMS}


def test_rotation_to_quaternion_every_branch(rng):
    from comanip_ros.conversion.outputs import rotation_to_quaternion

    rotations = [np.eye(3), np.diag([1.0, -1.0, -1.0]), np.diag([-1.0, 1.0, -1.0]), np.diag([-1.0, -1.0, 1.0])]
    rotations += [pin.Quaternion(rng.normal(size=4)).normalized().matrix() for _ in range(200)]
    for R in rotations:
        x, y, z, w = rotation_to_quaternion(R)
        assert w >= 0 and x * x + y * y + z * z + w * w == pytest.approx(1.0, abs=1e-14)
        np.testing.assert_allclose(pin.Quaternion(w, x, y, z).matrix(), R, atol=1e-12)


# ---------------------------------------------------------------------------- hostile input (issues 9, 12)
@pytest.mark.parametrize("what", ["joint_velocity", "joint_position", "imu", "odometry"])
def test_huge_finite_inputs_are_rejected_and_outputs_stay_finite(what, talos_pipeline_parts):
    robot, q = talos_pipeline_parts
    pipeline = BalancePipeline(talos_config(imu_topic="/imu", odometry_topic="/odom"), T)
    good = joint_state_of(robot, q, v=np.zeros(robot.nv))
    assert pipeline.on_joint_state(good, now=0.0) is not None
    for huge in (1e160, 1e200, 2e9):
        if what.startswith("joint"):
            msg = joint_state_of(robot, q, v=np.zeros(robot.nv))
            (msg.velocity if what == "joint_velocity" else msg.position)[4] = huge
            assert pipeline.on_joint_state(msg, now=0.01) is None
            assert pipeline.last_reason == "range" and msg.name[4] in pipeline.last_error
        elif what == "imu":
            pipeline.on_imu(imu((0, 0, 0, 1), omega=(huge, 0, 0)), now=0.01)
            assert pipeline.last_reason == "base"
        else:
            pipeline.on_odometry(odometry((0, 0, 0, 1), twist=(0, 0, 0, 0, 0, huge)), now=0.01)
            assert pipeline.last_reason == "base"
        # The next sample is evaluated with finite numbers: the bad input did not poison the state.
        r = pipeline.on_joint_state(good, now=0.02)
        assert r is not None and r.base.source == "contacts"
        numbers = [r.center.vector.x, r.center.vector.y, r.center.vector.z, r.horizontal_area.data,
                   r.radii.vector.x, r.axes.pose.orientation.w]
        assert all(math.isfinite(x) for x in numbers)
    status = {s.name: s for s in pipeline.diagnostics(0.03).status}
    where = "comanip: joint_states" if what.startswith("joint") else "comanip: base orientation"
    assert status[where].level == T.DiagnosticStatus.WARN and "rejected" in status[where].message
    # A velocity of a plausible size still counts.
    fast = joint_state_of(robot, q, v=np.full(robot.nv, 50.0))
    assert pipeline.on_joint_state(fast, now=1.1) is not None


def test_results_that_overflow_are_rejected_not_published(talos_pipeline_parts):
    robot, q = talos_pipeline_parts
    pipeline = BalancePipeline(talos_config(), T)
    v = np.zeros(robot.nv)
    v[6:] = 9.9e8  # just inside the bound: the squares still fit ...
    assert pipeline.on_joint_state(joint_state_of(robot, q, v=v), now=0.0) is not None
    prepared = pipeline.prepare(0.0)
    prepared.v[:] = 1e200  # ... but nothing keeps an evaluation from overflowing: it is caught
    assert pipeline.finish(prepared, None, 0.0) is None
    assert pipeline.last_reason == "nonfinite"
    status = {s.name: s for s in pipeline.diagnostics(1.0).status}["comanip: evaluation"]
    assert status.level == T.DiagnosticStatus.ERROR and "non-finite" in status.message


def test_bad_contact_and_base_messages_are_reported_where_users_look(talos_pipeline_parts):
    robot, q = talos_pipeline_parts
    contact = {f: {"kind": "surface", "source": "wrench", "topic": f"/{f}_ft"} for f in FEET}
    pipeline = BalancePipeline(PipelineConfig.from_parameters(
        {"urdf_path": TALOS_URDF, "contacts": list(FEET), "contact": contact, "imu_topic": "/imu"}), T)
    for k in range(5):
        for f in FEET:
            pipeline.on_contact(f, wrench(400.0), now=0.01 * k)
        pipeline.on_joint_state(joint_state_of(robot, q), now=0.01 * k)
    pipeline.on_contact(FEET[0], wrench(float("nan")), now=0.05)
    pipeline.on_imu(imu((0, 0, 0, 0)), now=0.05)
    for f in FEET:
        pipeline.on_contact(f, wrench(400.0), now=0.06)
    assert pipeline.on_joint_state(joint_state_of(robot, q), now=0.06) is not None
    status = {s.name: s for s in pipeline.diagnostics(0.07).status}
    assert status["comanip: joint_states"].level == T.DiagnosticStatus.OK
    assert status["comanip: contacts"].level == T.DiagnosticStatus.WARN
    assert "1 message(s) rejected" in status["comanip: contacts"].message
    assert "non-finite force" in status["comanip: contacts"].message
    assert status["comanip: base orientation"].level == T.DiagnosticStatus.WARN
    assert "Imu" in status["comanip: base orientation"].message


def test_a_backward_clock_jump_resets_time_based_state(talos_pipeline_parts):
    robot, q = talos_pipeline_parts
    pipeline = BalancePipeline(talos_config(max_rate=5.0, imu_topic="/imu"), T)
    quat = pin.Quaternion(pin.rpy.rpyToMatrix(0.1, 0.0, 0.0)).coeffs()
    evaluated = []
    for k in range(40):  # 10 s of joint states at 4 Hz ... then the bag loops back to 0
        t = 0.25 * k
        pipeline.on_imu(imu(quat), now=t)
        evaluated.append(pipeline.on_joint_state(joint_state_of(robot, q), now=t) is not None)
    assert all(evaluated)
    assert pipeline.markers(9.8) is not None
    # Back to 0.0: without the reset max_rate would hold every output until the clock passes 9.75 s.
    r = pipeline.on_joint_state(joint_state_of(robot, q), now=0.0)
    assert r is not None, pipeline.last_reason
    assert r.base.source == "contacts"  # the IMU message from 'the future' is dropped, not reused
    assert pipeline.clock_jumps == 1
    status = {s.name: s for s in pipeline.diagnostics(0.05).status}["comanip: evaluation"]
    assert status.level == T.DiagnosticStatus.WARN and "clock jumped back" in status.message
    # The markers state started over too: fresh markers of the new evaluation, not the old ones.
    markers = pipeline.markers(0.05)
    assert markers.markers[0].action == T.Marker.ADD
    assert (markers.markers[0].header.stamp.sec, markers.markers[0].header.stamp.nanosec) == (0, 0)
    # Small backward steps (thread and clock jitter) are not jumps.
    pipeline.on_joint_state(joint_state_of(robot, q), now=0.2)
    pipeline.on_joint_state(joint_state_of(robot, q), now=0.15)
    assert pipeline.clock_jumps == 1


def test_a_clock_jump_withdraws_stale_markers(talos_pipeline_parts):
    robot, q = talos_pipeline_parts
    pipeline = BalancePipeline(talos_config(), T)
    pipeline.on_joint_state(joint_state_of(robot, q), now=5.0)
    assert pipeline.markers(5.01).markers[0].action == T.Marker.ADD
    pipeline.on_contact_value("nope", True, now=1.0)  # any input at an earlier time: the jump
    assert pipeline.clock_jumps == 1
    assert pipeline.markers(1.01).markers[0].action == T.Marker.DELETE
    assert pipeline.markers(1.02) is None


def test_fast_diagnostics_judge_rates_over_a_long_enough_window(talos_pipeline_parts):
    robot, q = talos_pipeline_parts
    pipeline = BalancePipeline(talos_config(diagnostics_rate=100.0), T)
    levels, rates = [], []
    for k in range(300):  # 3 s of diagnostics at 100 Hz beside joint states at 20 Hz
        t = 0.01 * k
        if k % 5 == 0:
            pipeline.on_joint_state(joint_state_of(robot, q), now=t)
        status = {s.name: s for s in pipeline.diagnostics(t + 0.001).status}["comanip: evaluation"]
        levels.append(status.level)
        values = {kv.key: kv.value for kv in status.values}
        if "rate (Hz)" in values and k > 120:
            rates.append(float(values["rate (Hz)"]))
    assert levels[5:].count(T.DiagnosticStatus.WARN) == 0
    assert min(rates) > 15.0 and max(rates) < 25.0


def _status_texts(statuses) -> list:
    return [(s.name, s.level, s.message, tuple((kv.key, kv.value) for kv in s.values)) for s in statuses]


def test_diagnostics_judge_a_frozen_snapshot_not_the_pipeline(talos_pipeline_parts):
    """The statuses of a snapshot are those the pipeline reports at its time, and stay so however
    the pipeline goes on (new rejections, a clock jump, the window reset): they read no pipeline."""
    import dataclasses

    from comanip_ros.pipeline.diagnostics import statuses
    robot, q = talos_pipeline_parts
    pipeline = BalancePipeline(talos_config(), T)
    pipeline.on_joint_state(joint_state_of(robot, q), 0.0)
    bad = joint_state_of(robot, q)
    bad.position[0] = math.nan
    pipeline.on_joint_state(bad, 0.1)
    snapshot = pipeline.snapshot(0.5)
    reported = _status_texts(pipeline.diagnostics(0.5).status)
    assert _status_texts(statuses(snapshot)) == reported
    assert dict(reported[1][3])["rejected in window"] == "1"  # the NaN, in the joint_states status
    for k in range(5):  # the pipeline goes on: rejections, evaluations, a jump back, windows reset
        pipeline.on_joint_state(bad, 0.6 + k)
        pipeline.on_joint_state(joint_state_of(robot, q), 0.7 + k)
        pipeline.diagnostics(0.8 + k)
    pipeline.on_joint_state(joint_state_of(robot, q), 0.2)
    assert _status_texts(pipeline.diagnostics(0.5).status) != reported
    assert _status_texts(statuses(snapshot)) == reported
    with pytest.raises(dataclasses.FrozenInstanceError):
        snapshot.last_error = ""
    with pytest.raises(TypeError):
        snapshot.window.rejected["nan"] = 0


def test_unknown_joint_names_are_bounded_whatever_a_sender_sends(talos_pipeline_parts, logged):
    from comanip_ros.pipeline.joints import MAX_REMEMBERED_NAMES

    robot, q = talos_pipeline_parts
    pipeline = BalancePipeline(talos_config(), T)
    good = joint_state_of(robot, q)
    for k in range(300):
        names = list(good.name) + [f"junk_{k}_{i}" for i in range(100)]
        assert pipeline.on_joint_state(joint_state(names, np.append(good.position, np.zeros(100))),
                                       now=0.01 * k) is not None
    huge = list(good.name) + [f"name{i}" * 20 for i in range(10_000)]
    pipeline.on_joint_state(joint_state(huge, np.append(good.position, np.zeros(10_000))), now=3.1)
    assert len(pipeline.merger.warned_unknown) <= MAX_REMEMBERED_NAMES
    assert pipeline.merger.unknown_names_seen == 300 * 100 + 10_000
    assert 1 <= len([r for r in logged if "ignoring joints" in r.getMessage()]) <= 2
    assert all(len(r.getMessage()) < 2000 for r in logged)
    status = {s.name: s for s in pipeline.diagnostics(3.2).status}["comanip: joint_states"]
    value = {kv.key: kv.value for kv in status.values}["ignored joint names"]
    assert value.startswith("40000: ") and len(value) < 400
    later = {s.name: s for s in pipeline.diagnostics(4.5).status}
    assert sum(len(kv.value) for s in later.values() for kv in s.values) < 4000


def test_outputs_in_another_frame_of_the_model(talos_pipeline_parts):
    robot, q0 = talos_pipeline_parts
    quat = pin.Quaternion(pin.rpy.rpyToMatrix(0.05, -0.1, 0.3)).coeffs()
    q = _base_q(q0, quat)
    pipeline = BalancePipeline(talos_config(frame_id="left_sole_link", odometry_topic="/odom"), T)
    pipeline.on_odometry(odometry(quat), now=0.0)
    r = pipeline.on_joint_state(joint_state_of(robot, q), now=0.0)
    direct = ManipulabilityAnalyzer(robot, PRESETS["talos"].contacts).compute(q)
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, q)
    sole = data.oMf[robot.model.getFrameId("left_sole_link")]
    c = r.center.vector
    np.testing.assert_allclose([c.x, c.y, c.z], sole.rotation.T @ direct.center, rtol=1e-10, atol=1e-10)
    p = r.axes.pose.position
    np.testing.assert_allclose([p.x, p.y, p.z], sole.rotation.T @ (direct.com - sole.translation), atol=1e-12)
    o = r.axes.pose.orientation
    axes = pin.Quaternion(o.w, o.x, o.y, o.z).matrix()
    for i in range(3):
        assert abs(axes[:, i] @ (sole.rotation.T @ direct.axes[:, i])) == pytest.approx(1.0, abs=1e-9)
    assert r.radii.header.frame_id == "left_sole_link"
    marker = pipeline.markers(0.01).markers[0]
    assert marker.header.frame_id == "left_sole_link"
    np.testing.assert_allclose([marker.pose.position.x, marker.pose.position.y, marker.pose.position.z],
                               [p.x, p.y, p.z], atol=1e-12)


def test_an_output_frame_outside_the_model_is_refused():
    with pytest.raises(ModelError, match="frame_id 'no_such_frame' is not a frame of the model"):
        BalancePipeline(talos_config(frame_id="no_such_frame"), T)


@pytest.mark.parametrize("text, message", [
    ("/**:\n  ros__parameters: [1, 2]\n", "'ros__parameters' of '/\\*\\*' must be a mapping, got list"),
    ("/**:\n  ros__parameters: hello\n", "must be a mapping, got str"),
    ("/**:\n  ros__parameters:\n    contact: &a {x: *a}\n", "contains itself"),
    ("/**:\n  ros__parameters:\n    contacts: &a [*a]\n", "contains itself"),
    ("/**:\n  ros__parameters:\n    max_rate: [1\n", "not valid YAML: .* at line \\d+, column \\d+$"),
    ("- a\n- b\n", "must be a mapping of node names"),
    ("other_node:\n  ros__parameters: {max_rate: 5.0}\n", "no 'ros__parameters' block for node 'comanip'"),
])
def test_bad_parameter_files_give_one_line(text, message, tmp_path):
    path = tmp_path / "params.yaml"
    path.write_text(text)
    with pytest.raises(ParameterError, match=message) as info:
        load_parameter_file(path)
    assert "\n" not in str(info.value) and str(path) in str(info.value)


def test_parameter_files_with_several_nodes_apply_as_ros_does(tmp_path, logged):
    path = tmp_path / "params.yaml"
    path.write_text("robot_state_publisher:\n  ros__parameters: {publish_frequency: 50.0}\n"
                    "/**:\n  ros__parameters: {max_rate: 5.0, marker_rate: 10.0}\n"
                    "/robot1/comanip:\n  ros__parameters: {max_rate: 7.0}\n")
    params = load_parameter_file(path)
    assert params == {"max_rate": 7.0, "marker_rate": 10.0}
    assert any("robot_state_publisher" in r.getMessage() for r in logged)


@pytest.mark.parametrize("frame_id", ["", "a", "abc", "abcd", "base_link", "abcdefgh", "pelvis_ütf8"])
def test_the_serialised_outputs_equal_the_messages_serialised_by_rosbags(frame_id, talos_pipeline_parts, rng):
    """The node publishes CDR bytes of its own (CycleEncoder): byte for byte what the output
    messages serialise to, for every frame_id length (the string's padding changes with it)."""
    from comanip_ros.conversion.encode import CycleEncoder

    robot, q0 = talos_pipeline_parts
    pipeline = BalancePipeline(talos_config(odometry_topic="/odom"), T)
    pipeline.model.frame_id = frame_id  # (another name: the string padding of the encodings)
    encoder = CycleEncoder(frame_id)
    for k in range(5):
        quat = pin.Quaternion(rng.normal(size=4)).normalized().coeffs()
        pipeline.on_odometry(odometry(quat, twist=rng.normal(size=6)), now=0.01 * k)
        v = rng.normal(size=robot.nv)
        result = pipeline.on_joint_state(joint_state_of(robot, q0, v=v, t=1234.5 + 0.001 * k), now=0.01 * k)
        ours = encoder.cycle(result)
        theirs = [serialize(m) for m in (result.radii, result.axes, result.center, result.horizontal_area)]
        assert list(ours) == theirs


def node_doc_parameter_table() -> str:
    """docs/node.md's parameter table as the schema gives it."""
    from comanip_ros.pipeline.config import CONTACT_PARAMS, PARAMS

    def default(v):
        if isinstance(v, list):
            v = [x for x in v if x != ""]
            return "`" + (repr(v) if v and v != [0.0] else "[]") + "`"
        if isinstance(v, bool):
            return f"`{str(v).lower()}`"
        return f"`{v}`" if v != "" else '`""`'

    def bounds(p):
        return "" if p.range is None else f"{p.range[0]:g} .. {p.range[1]:g}"

    rows = ["| parameter | default | run time | range | meaning |", "|---|---|---|---|---|"]
    rows += [f"| `{p.name}` | {default(p.default)} | {'yes' if p.dynamic else ''} | {bounds(p)} | {p.description} |"
             for p in PARAMS]
    rows += [f"| `contact.<frame>.{p.name}` | {default(p.default)} |  | {bounds(p)} | {p.description} |"
             for p in CONTACT_PARAMS]
    return "\n".join(rows)


def test_the_node_doc_parameter_table_is_the_schema():
    from pathlib import Path

    page = (Path(__file__).resolve().parent.parent / "docs" / "node.md").read_text()
    assert node_doc_parameter_table() in page


# ---------------------------------------------------------------------------- the torque-limit set (issue 10)
def test_the_torque_limit_set_beside_the_ellipsoid(talos_pipeline_parts, rng):
    from comanip_ros.conversion.encode import CycleEncoder
    from comanip_ros.conversion.outputs import FEASIBLE_NAMESPACES

    robot, q0 = talos_pipeline_parts
    pipeline = BalancePipeline(talos_config(odometry_topic="/odom", feasible_set="torque", marker_scale=0.003), T)
    quat = pin.Quaternion(pin.rpy.rpyToMatrix(0.1, -0.05, 0.4)).coeffs()
    q = _base_q(q0, quat)
    pipeline.on_odometry(odometry(quat), now=0.0)
    r = pipeline.on_joint_state(joint_state_of(robot, q, t=5.5), now=0.0)
    direct = ManipulabilityAnalyzer(robot, PRESETS["talos"].contacts).compute(q)
    z = direct.feasible
    area, guaranteed, polygon = r.feasible
    assert area.data == pytest.approx(z.horizontal.area, rel=1e-9)
    assert guaranteed.data == pytest.approx(z.horizontal.guaranteed_acceleration, rel=1e-9)
    # the polygon: in the horizontal plane through the CoM, the projection's shape around cddot_vg, scaled
    R = direct.base_rotation
    points = np.array([[p.x, p.y, p.z] for p in polygon.polygon.points])
    world = (points - R.T @ direct.com) @ R.T / 0.003  # back to world accelerations relative to cddot_vg
    assert np.abs(world[:, 2]).max() < 1e-4  # float32
    np.testing.assert_allclose(world[:, :2], z.horizontal.vertices - z.center[:2], atol=1e-3)
    assert polygon.header.frame_id == "base_link" and (polygon.header.stamp.sec, polygon.header.stamp.nanosec) == (5, 5e8)
    # the node's serialised messages are these, byte for byte
    ours = CycleEncoder("base_link").feasible(r, 0.003)
    assert list(ours) == [serialize(m) for m in r.feasible]
    # markers: the zonotope's triangles and its projection, withdrawn when switched off at run time
    markers = pipeline.markers(0.01)
    by_ns = {m.ns: m for m in markers.markers}
    triangles = by_ns["comanip/feasible"]
    assert triangles.type == T.Marker.TRIANGLE_LIST and len(triangles.points) % 3 == 0 and triangles.color.a < 1
    corners = np.array([[p.x, p.y, p.z] for p in triangles.points])
    hull = (corners - R.T @ direct.com) @ R.T / 0.003 + z.center
    assert np.all(z.contains(hull, tol=1e-6))
    pipeline.set_parameters({"feasible_set": "none"})
    pipeline.on_joint_state(joint_state_of(robot, q, t=5.6), now=0.02)
    withdrawn = {m.ns: m.action for m in pipeline.markers(0.03).markers}
    assert all(withdrawn[ns] == T.Marker.DELETE for ns in FEASIBLE_NAMESPACES)
    assert "comanip/feasible" not in {m.ns for m in pipeline.markers(0.04).markers}


def test_the_guaranteed_acceleration_drives_the_balance_status(talos_pipeline_parts):
    robot, q = talos_pipeline_parts
    pipeline = BalancePipeline(talos_config(feasible_set="torque"), T)
    r = pipeline.on_joint_state(joint_state_of(robot, q), now=0.0)
    guaranteed = r.ellipsoid.feasible.horizontal.guaranteed_acceleration
    assert guaranteed > 0
    levels = {}
    for warn, error in ((0.0, 0.0), (guaranteed * 2, 0.0), (guaranteed * 3, guaranteed * 2)):
        pipeline.set_parameters({"guaranteed_acceleration_warn": warn, "guaranteed_acceleration_error": error})
        status = {s.name: s for s in pipeline.diagnostics(0.01).status}["comanip: balance"]
        levels[(warn, error)] = status.level
        assert "guaranteed horizontal acceleration" in status.message
    assert list(levels.values()) == [T.DiagnosticStatus.OK, T.DiagnosticStatus.WARN, T.DiagnosticStatus.ERROR]
    with pytest.raises(ParameterError, match="guaranteed_acceleration_error"):
        pipeline.set_parameters({"guaranteed_acceleration_warn": 1.0, "guaranteed_acceleration_error": 2.0})


def test_the_torque_limit_set_needs_torque_limits():
    from test_model import MIXED

    urdf = MIXED.format(wheel_limit="", slide_effort="50")
    with pytest.raises(ParameterError, match="feasible_set 'torque' needs torque limits.*wheel_joint"):
        BalancePipeline(PipelineConfig.from_parameters(
            {"robot_description": urdf, "floating_base": False, "weighting": "identity", "feasible_set": "torque"}), T)
    pipeline = BalancePipeline(PipelineConfig.from_parameters(
        {"robot_description": urdf, "floating_base": False, "weighting": "identity"}), T)
    with pytest.raises(ParameterError, match="wheel_joint"):
        pipeline.set_parameters({"feasible_set": "torque"})
    assert pipeline.config.feasible_set == "none"


def test_the_friction_set_messages_and_their_serialised_form(talos_pipeline_parts):
    """The friction set's four messages (as the node publishes them, serialised by CycleEncoder and
    byte-equal to the messages), its markers and its balance status."""
    from comanip_ros.conversion.encode import CycleEncoder
    from comanip_ros.pipeline.friction import friction_numbers

    robot, q = talos_pipeline_parts
    pipeline = BalancePipeline(talos_config(feasible_set="friction", feasible_rate=10.0), T)
    r = pipeline.on_joint_state(joint_state_of(robot, q, t=3.5), now=0.0)
    assert pipeline.friction_due(0.0)
    numbers = friction_numbers(r.ellipsoid.friction, polytope=True)
    pipeline.asked_friction(0.0)
    pipeline.set_friction(numbers, r)
    assert not pipeline.friction_due(0.05) and pipeline.friction_due(0.11)
    messages = pipeline.friction_messages(numbers)
    assert messages[0].data == pytest.approx(r.ellipsoid.friction.horizontal.area, rel=1e-12)
    assert messages[3].data is False and len(messages[2].polygon.points) == len(numbers.vertices)
    assert list(CycleEncoder("base_link").friction(numbers, pipeline.config.marker_scale)) == \
        [serialize(m) for m in messages]
    by_ns = {m.ns: m for m in pipeline.markers(0.01).markers}
    assert by_ns["comanip/feasible"].type == T.Marker.TRIANGLE_LIST  # the polytope
    assert len(by_ns["comanip/feasible_horizontal"].points) == len(numbers.vertices) + 1
    balance = {s.name: s for s in pipeline.diagnostics(0.02).status}["comanip: balance"]
    assert "friction set: guaranteed horizontal acceleration" in balance.message


# ---------------------------------------------------------------------------- markers as bytes
def test_the_marker_constants_are_the_message_definitions():
    from comanip_ros.conversion import outputs

    for name in ("ARROW", "SPHERE", "LINE_STRIP", "LINE_LIST", "TEXT_VIEW_FACING", "TRIANGLE_LIST", "ADD", "DELETE"):
        assert getattr(outputs, name) == getattr(T.Marker, name), name


@pytest.mark.parametrize("frame_id", ["", "a", "abc", "base_link", "pelvis_ütf8"])
@pytest.mark.parametrize("feasible_set", ["none", "torque", "friction"])
def test_the_serialised_markers_equal_the_marker_array_serialised_by_rosbags(frame_id, feasible_set,
                                                                             talos_pipeline_parts, rng):
    """The node publishes ``~/markers`` as bytes of its own (marker_array_bytes: a feasible set's
    mesh is thousands of points): byte for byte the MarkerArray the bag tools write, for the
    ellipsoid's markers, the sets' (mesh and projection, the friction set's own stamp), the DELETEs
    when a set is switched off and when the evaluations stop."""
    from comanip_ros.conversion.encode import marker_array_bytes
    from comanip_ros.conversion.outputs import marker_array
    from comanip_ros.pipeline.friction import friction_numbers

    robot, q0 = talos_pipeline_parts
    pipeline = BalancePipeline(talos_config(odometry_topic="/odom", feasible_set=feasible_set), T)
    pipeline.model.frame_id = frame_id  # (another name: the string padding of the encodings)
    sent = []
    for k in range(3):
        quat = pin.Quaternion(rng.normal(size=4)).normalized().coeffs()
        pipeline.on_odometry(odometry(quat), now=0.6 * k)
        r = pipeline.on_joint_state(joint_state_of(robot, q0, v=rng.normal(size=robot.nv), t=77.25 + k), now=0.6 * k)
        if feasible_set == "friction":
            pipeline.asked_friction(0.6 * k)
            numbers = friction_numbers(r.ellipsoid.friction, polytope=True)
            numbers.stamp = type(r.stamp)(sec=70 + k, nanosec=5)
            pipeline.set_friction(numbers, r)
        sent.append(pipeline.marker_set(0.6 * k + 0.01))
    pipeline.set_parameters({"feasible_set": "none"})
    pipeline.on_joint_state(joint_state_of(robot, q0, t=80.0), now=2.0)
    sent.append(pipeline.marker_set(2.01))  # the sets' DELETEs beside the ellipsoid's markers
    sent.append(pipeline.marker_set(10.0))  # stale: every DELETE
    kinds = set()
    for markers in sent:
        assert markers is not None
        kinds |= {(m.ns, m.action, len(m.points) > 100) for m in markers.specs}
        assert marker_array_bytes(markers) == serialize(marker_array(T, markers))
    if feasible_set != "none":
        assert ("comanip/feasible", T.Marker.ADD, True) in kinds  # a mesh was among them
        assert ("comanip/feasible", T.Marker.DELETE, False) in kinds
    assert ("comanip/label", T.Marker.DELETE, False) in kinds


@pytest.mark.parametrize("source", ["bool", "wrench"])
def test_a_contact_source_never_heard_from_is_unknown_not_off(source, talos_pipeline_parts):
    """Issue 26: joint states before the first contact message were evaluated as a flight phase (area
    ~1e-26, published). Now such a sample is not evaluated (``contact_unknown``), nothing is
    published, the contacts status names the silent sources; once every source is heard the cycle is
    evaluated as the core evaluates it."""
    robot, q = talos_pipeline_parts
    contact = {f: {"kind": "surface", "source": source, "topic": f"/{f}", "force_on": 60.0, "force_off": 30.0}
               for f in FEET}
    pipeline = BalancePipeline(PipelineConfig.from_parameters(
        {"urdf_path": TALOS_URDF, "contacts": list(FEET), "contact": contact, "base_orientation": "level"}), T)
    on, off = (boolean(True), boolean(False)) if source == "bool" else (wrench(400.0), wrench(0.0))

    def status(now):
        return {s.name: s for s in pipeline.diagnostics(now).status}

    for k in range(3):
        assert pipeline.on_joint_state(joint_state_of(robot, q), 0.01 * k) is None
        assert pipeline.last_reason == "contact_unknown" and pipeline.last is None
    assert pipeline.markers(0.03) is None  # nothing to show, nothing withdrawn
    found = status(0.03)
    contacts = found["comanip: contacts"]
    assert contacts.level == T.DiagnosticStatus.WARN
    assert contacts.message.startswith(f"no message yet from {FEET[0]}, {FEET[1]}: contact state unknown, 3 "
                                       f"joint_states sample(s) not evaluated"), contacts.message
    assert found["comanip: joint_states"].level == T.DiagnosticStatus.OK  # the joint states are fine
    assert found["comanip: balance"].level == T.DiagnosticStatus.STALE
    pipeline.on_contact(FEET[0], on, 0.04)
    assert pipeline.on_joint_state(joint_state_of(robot, q), 0.05) is None  # one still silent
    assert status(1.1)["comanip: contacts"].message.startswith(f"no message yet from {FEET[1]}:")
    for frame in FEET:
        pipeline.on_contact(frame, on, 1.1)
    double = pipeline.on_joint_state(joint_state_of(robot, q), 1.2)
    qq = _base_q(q, (0, 0, 0, 1))
    direct = ManipulabilityAnalyzer(robot, PRESETS["talos"].contacts).compute(qq)
    assert double is not None and double.horizontal_area.data == pytest.approx(direct.horizontal_area, rel=1e-12)
    assert status(1.2)["comanip: contacts"].level == T.DiagnosticStatus.OK
    assert pipeline.totals["rejected_contact_unknown"] == 4
    # A clock jump makes the sources stale, not unheard: still evaluated (held).
    pipeline.reset_time(0.0, "test")
    assert pipeline.on_joint_state(joint_state_of(robot, q), 0.01) is not None
    # Every source heard, every one off: a flight phase, exactly zero (it was round-off, 1e-25).
    for frame in FEET:
        pipeline.on_contact(frame, off, 0.02)
    flight = pipeline.on_joint_state(joint_state_of(robot, q), 0.03)
    assert flight is not None and flight.contacts == ()
    assert flight.horizontal_area.data == 0.0 and flight.ellipsoid.volume == 0.0
    assert [flight.radii.vector.x, flight.radii.vector.y, flight.radii.vector.z] == [0.0, 0.0, 0.0]


@pytest.mark.parametrize("name", ["talos", "go2"])
@pytest.mark.parametrize("weighting", ["torque_limits", "identity", "joint_accelerations"])
def test_a_free_body_in_flight_has_exactly_no_ellipsoid(name, weighting, robots, rng):
    """No contact on a floating base: only gravity acts, so no torque moves the CoM and it falls with
    gravity whatever the velocity (Newton: m cddot = m g). Exactly: the constrained dynamics of the
    oracle agree to round-off, and the result is zero, not 1e-25."""
    from oracle import kkt_com_acceleration

    robot = robots[name]
    q = PRESETS[name].standing_configuration(robot)
    v = rng.normal(size=robot.nv)
    e = ManipulabilityAnalyzer(robot, [], weighting).compute(q, v)
    gravity = np.asarray(robot.model.gravity.linear, dtype=float)
    assert e.horizontal_area == 0.0 and e.volume == 0.0 and e.radii.tolist() == [0.0, 0.0, 0.0]
    assert not e.matrix.any() and not e.Jtau.any() and e.center.tolist() == gravity.tolist()
    tau = rng.uniform(-1.0, 1.0, size=robot.num_actuated) * robot.torque_limits()
    truth = kkt_com_acceleration(robot, [], q, v, tau)
    np.testing.assert_allclose(truth, e.center + e.Jtau @ tau, atol=1e-9 * np.linalg.norm(gravity))
