"""Model loading, joint bookkeeping, effort limits and every bad input a user can give."""

import math
import re
import subprocess
import sys
import warnings

import numpy as np
import pinocchio as pin
import pytest

from comanip_ros import (
    ConfigurationError,
    Contact,
    ContactError,
    ManipulabilityAnalyzer,
    ModelError,
    PlaceholderLimitWarning,
    RobotModel,
    TorqueLimitError,
    UnknownJointError,
)
from comanip_ros.core.robots import PRESETS, example_robot_data_dir
from oracle import constrained_jtau

MIXED = """<?xml version="1.0"?>
<robot name="mixed">
  <link name="base"><inertial><mass value="2"/><inertia ixx="0.1" iyy="0.1" izz="0.1" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="wheel"><inertial><origin xyz="0.1 0 0"/><mass value="1"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="slider"><inertial><origin xyz="0 0.1 0"/><mass value="1"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="arm"><inertial><origin xyz="0 0 0.2"/><mass value="1"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="foot"/>
  <joint name="wheel_joint" type="continuous"><parent link="base"/><child link="wheel"/><axis xyz="0 1 0"/>{wheel_limit}</joint>
  <joint name="slide_joint" type="prismatic"><parent link="wheel"/><child link="slider"/><axis xyz="1 0 0"/>
    <limit effort="{slide_effort}" lower="-1" upper="1" velocity="1"/></joint>
  <joint name="arm_joint" type="revolute"><parent link="slider"/><child link="arm"/><axis xyz="0 0 1"/>
    <limit effort="7" lower="-2" upper="2" velocity="1"/></joint>
  <joint name="foot_joint" type="fixed"><parent link="arm"/><child link="foot"/><origin xyz="0 0 0.4"/></joint>
  <transmission name="t"><joint name="arm_joint"/></transmission>
</robot>
"""


def mixed(wheel_limit='<limit effort="3" velocity="1"/>', slide_effort="50", **kwargs):
    return RobotModel.from_urdf(MIXED.format(wheel_limit=wheel_limit, slide_effort=slide_effort), **kwargs)


def test_joint_bookkeeping_continuous_prismatic_revolute():
    robot = mixed()
    assert robot.floating_base and robot.nq == 7 + 4 and robot.nv == 6 + 3
    wheel, slide, arm = (robot.joint(n) for n in ("wheel_joint", "slide_joint", "arm_joint"))
    assert wheel.continuous and (wheel.idx_q, wheel.nq, wheel.idx_v, wheel.nv) == (7, 2, 6, 1)
    assert (slide.idx_q, slide.idx_v) == (9, 7) and (arm.idx_q, arm.idx_v) == (10, 8)
    np.testing.assert_array_equal(robot.actuated_dofs, [6, 7, 8])
    np.testing.assert_array_equal(robot.effort_limits, [3.0, 50.0, 7.0])  # transmission <joint> ignored
    # A continuous joint's (cos, sin) pair is what Pinocchio rotates by.
    q = robot.neutral()
    q[wheel.q_slice] = (math.cos(0.7), math.sin(0.7))
    data = robot.model.createData()
    pin.forwardKinematics(robot.model, data, q)
    R = data.oMi[wheel.joint_id].rotation
    assert R[0, 2] == pytest.approx(math.sin(0.7)) and R[0, 0] == pytest.approx(math.cos(0.7))


def test_fixed_base_passive_joints_and_overrides():
    robot = mixed(floating_base=False, passive_joints=("wheel_joint",), effort_limits={"arm_joint": 9.0})
    assert not robot.floating_base and robot.nv == 3
    np.testing.assert_array_equal(robot.actuated_dofs, [1, 2])
    np.testing.assert_array_equal(robot.effort_limits, [50.0, 9.0])
    analyzer = ManipulabilityAnalyzer(robot, [Contact("foot", "point")])
    e = analyzer.compute(robot.random_configuration(np.random.default_rng(1)))
    assert e.Jtau.shape == (3, 2) and np.all(np.isfinite(e.matrix))
    # The override is in the ellipsoid as (17) says: A = Jtau diag(k tau_max^2) Jtau^T with the overridden
    # limit, Jtau from the oracle (here without the contact, which locks the slide; the arm's links keep
    # their CoM on its axis, so the slide's limit is the one that shows).
    q = robot.random_configuration(np.random.default_rng(2))
    Jtau = constrained_jtau(robot, (), q)
    assert np.abs(Jtau[:, 0]).max() > 1e-3
    for overrides, limits in (({"arm_joint": 9.0}, [50.0, 9.0]), ({"slide_joint": 20.0}, [20.0, 7.0])):
        robot.set_effort_limits(overrides)
        np.testing.assert_array_equal(robot.effort_limits, limits)
        A = ManipulabilityAnalyzer(robot, ()).compute(q).matrix
        expected = (Jtau * (2 * np.array(limits) ** 2)) @ Jtau.T
        np.testing.assert_allclose(A, expected, rtol=1e-9, atol=1e-12 * np.abs(expected).max())


def test_an_effort_override_changes_a_real_robots_ellipsoid_by_its_column(robots, rng):
    """Go2, one knee's limit doubled: A changes by the rank-one term k (new^2 - old^2) g g^T of that joint's
    oracle column g (the ellipsoid of the unchanged joints stays), and the zonotope follows."""
    preset = PRESETS["go2"]
    robot = preset.load()  # its own: the session's robots keep their limits
    q = robot.random_configuration(rng)
    before = ManipulabilityAnalyzer(robot, preset.contacts).compute(q)
    joint = "FL_calf_joint"
    i = robot.actuated_names.index(joint)
    old = robot.effort_limits[i]
    robot.set_effort_limits({joint: 2.0 * old})
    after = ManipulabilityAnalyzer(robot, preset.contacts).compute(q)
    g = constrained_jtau(robot, preset.contacts, q)[:, i]
    k = robot.num_actuated
    expected = before.matrix + k * 3.0 * old**2 * np.outer(g, g)
    np.testing.assert_allclose(after.matrix, expected, rtol=1e-8, atol=1e-10 * np.abs(expected).max())
    assert after.feasible.s_out <= 1.0 + 1e-9 and after.feasible.s_in >= (1.0 - 1e-9) / math.sqrt(k)


def test_an_analyzer_follows_effort_limit_overrides_made_after_it(rng):
    preset = PRESETS["go2"]
    robot = preset.load()
    q = robot.random_configuration(rng)
    analyzer = ManipulabilityAnalyzer(robot, preset.contacts)
    analyzer.compute(q)
    robot.set_effort_limits({name: 2.0 * limit for name, limit in zip(robot.actuated_names, robot.effort_limits)})
    fresh = ManipulabilityAnalyzer(robot, preset.contacts).compute(q)
    e = analyzer.compute(q)
    assert e.feasible.s_out <= 1.0 + 1e-9
    np.testing.assert_allclose(e.matrix, fresh.matrix, rtol=1e-12)


def test_load_from_path_and_string_agree(tmp_path):
    path = tmp_path / "m.urdf"
    path.write_text(MIXED.format(wheel_limit="", slide_effort="5"))
    from_path = RobotModel.from_urdf(path)
    from_str_path = RobotModel.from_urdf(str(path))
    from_xml = RobotModel.from_urdf(path.read_text())
    assert from_path.nq == from_str_path.nq == from_xml.nq
    assert from_path.name == "mixed"


@pytest.mark.parametrize(
    "wheel_limit, overrides, culprit",
    [("", {}, "'wheel_joint' (missing)"), ('<limit effort="0" velocity="1"/>', {}, "'wheel_joint' (0.0)"),
     ('<limit effort="3" velocity="1"/>', {"slide_joint": -2.0}, "'slide_joint' (-2.0)"),
     ('<limit effort="3" velocity="1"/>', {"wheel_joint": math.nan}, "'wheel_joint' (nan)"),
     ('<limit effort="3" velocity="1"/>', {"arm_joint": math.inf}, "'arm_joint' (inf)")],
)
def test_bad_torque_limits_name_the_joint(wheel_limit, overrides, culprit):
    robot = mixed(wheel_limit=wheel_limit, effort_limits=overrides)
    with pytest.raises(TorqueLimitError, match=re.escape(culprit)):
        ManipulabilityAnalyzer(robot, [], "torque_limits")
    ManipulabilityAnalyzer(robot, [], "identity")  # other weightings do not need limits
    robot.set_effort_limits({"wheel_joint": 4.0, "slide_joint": 5.0})
    ManipulabilityAnalyzer(robot, [], "torque_limits")


def test_placeholder_limits_warn(robots):
    solo_urdf = PRESETS["solo12"].urdf_path()
    raw = RobotModel.from_urdf(solo_urdf)
    assert np.all(raw.effort_limits == 1000.0)
    with pytest.warns(PlaceholderLimitWarning, match="placeholders"):
        ManipulabilityAnalyzer(raw, PRESETS["solo12"].contacts)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        ManipulabilityAnalyzer(robots["solo12"], PRESETS["solo12"].contacts)  # preset overrides: no warning


def test_bad_urdfs(tmp_path):
    with pytest.raises(ModelError, match="cannot read URDF file"):
        RobotModel.from_urdf(tmp_path / "missing.urdf")
    with pytest.raises(ModelError, match="well-formed"):
        RobotModel.from_urdf("<robot name='x'><link name='a'></robot>")
    with pytest.raises(ModelError, match="root element"):
        RobotModel.from_urdf("<sdf version='1.6'/>")
    with pytest.raises(ModelError):
        RobotModel.from_urdf(12)
    with pytest.raises(ModelError, match="gravity"):
        mixed(gravity=(0, 0))
    with pytest.raises(UnknownJointError, match="unknown joint 'knee'"):
        mixed(passive_joints=("knee",))
    with pytest.raises(UnknownJointError, match="unknown joint 'elbow'"):
        mixed(effort_limits={"elbow": 3.0})


def test_a_joint_moving_no_mass_is_refused_naming_it():
    """A revolute joint whose links carry no inertia (the URDF's massless tip): M is singular at every
    configuration, so no ellipsoid exists; the load says which joint, and a mass there makes it load."""
    tip = ('<link name="tip"/><joint name="tip_joint" type="revolute"><parent link="arm"/><child link="tip"/>'
           '<origin xyz="0 0 0.4"/><axis xyz="1 0 0"/><limit effort="2" lower="-1" upper="1" velocity="1"/></joint>')
    text = MIXED.format(wheel_limit='<limit effort="3" velocity="1"/>', slide_effort="50").replace("</robot>", tip + "</robot>")
    with pytest.raises(ModelError, match=r"joint tip_joint moves no mass .*mass matrix is singular"):
        RobotModel.from_urdf(text, floating_base=False)
    weighty = text.replace('<link name="tip"/>', '<link name="tip"><inertial><origin xyz="0 0.1 0"/><mass value="0.2"/>'
                           '<inertia ixx="1e-4" iyy="1e-4" izz="1e-4" ixy="0" ixz="0" iyz="0"/></inertial></link>')
    robot = RobotModel.from_urdf(weighty, floating_base=False)
    assert "tip_joint" in robot.actuated_names
    assert np.all(np.isfinite(ManipulabilityAnalyzer(robot, ()).compute(robot.neutral()).matrix))


def test_unknown_frames_and_contact_kinds(robots):
    robot = robots["go2"]
    with pytest.raises(ContactError, match="unknown frame 'FL_paw'"):
        ManipulabilityAnalyzer(robot, [Contact("FL_paw")])
    with pytest.raises(ContactError, match="kind must be one of"):
        Contact("FL_foot", "line")
    analyzer = ManipulabilityAnalyzer(robot, [("FL_foot", "point"), "FR_foot"])
    assert analyzer.contacts == (Contact("FL_foot"), Contact("FR_foot"))
    with pytest.raises(ContactError):
        analyzer.contacts = [Contact("nope")]
    assert analyzer.contacts == (Contact("FL_foot"), Contact("FR_foot"))  # unchanged after refusal


def test_bad_configurations(robots, rng):
    robot = robots["go2"]
    analyzer = ManipulabilityAnalyzer(robot, PRESETS["go2"].contacts)
    q = robot.random_configuration(rng)
    with pytest.raises(ConfigurationError, match=r"shape \(19,\)"):
        analyzer.compute(q[:-1])
    with pytest.raises(ConfigurationError, match=r"shape \(18,\)"):
        analyzer.compute(q, np.zeros(17))
    bad = q.copy()
    bad[9] = np.nan
    with pytest.raises(ConfigurationError, match=r"indices \[9\]"):
        analyzer.compute(bad)
    with pytest.raises(ConfigurationError, match=r"indices \[4\]"):
        analyzer.compute(q, np.where(np.arange(18) == 4, np.inf, 0.0))
    zero_quat = q.copy()
    zero_quat[3:7] = 0.0
    with pytest.raises(ConfigurationError, match="zero quaternion"):
        analyzer.compute(zero_quat)
    # A slightly denormalised quaternion is renormalised, not rejected.
    scaled = q.copy()
    scaled[3:7] *= 1.001
    np.testing.assert_allclose(analyzer.compute(scaled).matrix, analyzer.compute(q).matrix, rtol=1e-10)
    # Huge but finite values are accepted (the fast finiteness check must not reject them).
    huge_v = np.zeros(18)
    huge_v[7] = 1e160
    with np.errstate(over="ignore", invalid="ignore"):  # absurd, but not the validator's to refuse
        assert analyzer.compute(q, huge_v) is not None


def test_random_configurations_respect_limits(robots, rng):
    robot = robots["talos"]
    for _ in range(10):
        q = robot.random_configuration(rng)
        assert np.linalg.norm(q[3:7]) == pytest.approx(1.0)
        assert np.all(q[7:] >= robot.model.lowerPositionLimit[7:] - 1e-12)
        assert np.all(q[7:] <= robot.model.upperPositionLimit[7:] + 1e-12)


def test_presets_stand_on_their_contacts(robots):
    for name, preset in PRESETS.items():
        robot = robots[name]
        q = preset.standing_configuration(robot)
        data = robot.model.createData()
        pin.framesForwardKinematics(robot.model, data, q)
        if preset.contacts:
            heights = [data.oMf[robot.frame_id(c.frame)].translation[2] for c in preset.contacts]
            assert min(heights) == pytest.approx(0.0, abs=1e-9) and max(heights) < 0.05, name


def test_example_robot_data_dir_env_override(monkeypatch, tmp_path):
    real = example_robot_data_dir()
    monkeypatch.setenv("EXAMPLE_ROBOT_DATA_DIR", str(tmp_path))
    assert example_robot_data_dir() == tmp_path
    monkeypatch.setenv("EXAMPLE_ROBOT_DATA_DIR", str(tmp_path / "nope"))
    assert example_robot_data_dir() == real


def test_importing_the_core_does_not_import_rclpy():
    code = "import sys, comanip_ros, comanip_ros.core; print('rclpy' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
