"""``ros2 launch comanip_ros demo.launch.py`` under a real ROS 2: the demo publisher plays the Talos
motion into comanip_node, every output topic comes, Ctrl-C to the launch's process group ends all.

The launch tests need ROS 2 and the package installed in a sourced colcon workspace; where either is
missing they skip, one by one, with the reason (``COMANIP_REQUIRE_ROS=1``: they fail instead, see
rosnode.py). The checks of the shipped viewer and diagnostics files need neither.
"""

from __future__ import annotations

import json
import math
import signal
import sys
import time
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parent.parent
READY = "comanip ready"
#: s: every output must have come this long after the node's ready line.
WITHIN = 10.0


@pytest.fixture
def ros():
    """rosnode (imported here: where ROS 2 is absent only the tests using it skip) and a probe node,
    with the package's demo launch installed and example-robot-data present."""
    import rosnode  # skips (or, with COMANIP_REQUIRE_ROS=1, fails) where rclpy is not installed

    rosnode.require_package()
    from ament_index_python.packages import get_package_share_directory

    launch_file = Path(get_package_share_directory("comanip_ros"), "launch", "demo.launch.py")
    if not launch_file.is_file():
        message = f"{launch_file} is not installed: re-run colcon build for comanip_ros"
        pytest.fail(message) if rosnode.REQUIRED else pytest.skip(message)
    from comanip_ros.core.robots import example_robot_data_dir
    from comanip_ros.exceptions import ModelError

    try:
        example_robot_data_dir()
    except ModelError as exc:
        pytest.fail(str(exc)) if rosnode.REQUIRED else pytest.skip(str(exc))
    probe = rosnode.Probe()
    try:
        yield rosnode, probe
    finally:
        probe.close()


def demo_launch(rosnode, *launch_args, namespace: str = ""):
    """``ros2 launch comanip_ros demo.launch.py`` in a session of its own, with its stop and clean-up."""
    return rosnode.NodeProcess(how="launch", launch_file="demo.launch.py", launch_args=launch_args,
                               namespace=namespace)


def _missing_packages() -> list:
    from ament_index_python.packages import PackageNotFoundError, get_package_share_directory

    missing = []
    for package in ("robot_state_publisher", "rviz2"):
        try:
            get_package_share_directory(package)
        except (PackageNotFoundError, ValueError):
            missing.append(package)
    return missing


def _subscribe_outputs(rosnode, probe, prefix: str, feasible: bool) -> dict:
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import PoseStamped, Vector3Stamped
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64, String
    from tf2_msgs.msg import TFMessage
    from visualization_msgs.msg import MarkerArray

    topics = {
        f"{prefix}/comanip/radii": Vector3Stamped,
        f"{prefix}/comanip/axes": PoseStamped,
        f"{prefix}/comanip/center": Vector3Stamped,
        f"{prefix}/comanip/horizontal_area": Float64,
        f"{prefix}/comanip/markers": MarkerArray,
        "/diagnostics": DiagnosticArray,
        f"{prefix}/joint_states": JointState,
        "/tf": TFMessage,
    }
    if feasible:
        topics[f"{prefix}/comanip/feasible/horizontal_area"] = Float64
    inboxes = {topic: probe.subscribe(cls, topic) for topic, cls in topics.items()}
    inboxes[f"{prefix}/robot_description"] = probe.subscribe(String, f"{prefix}/robot_description", rosnode.LATCHED)
    return inboxes


def _ready_and_outputs(rosnode, proc, inboxes) -> float:
    """Wait for the node's ready line, then for every topic; the seconds from the line to the last one."""
    assert proc.wait_output(READY, 90.0), f"no '{READY}' line:\n{proc.output()}"
    ready = time.monotonic()
    rosnode.wait_for(lambda: all(len(inbox) for inbox in inboxes.values()), WITHIN, period=0.05)
    silent = [topic for topic, inbox in inboxes.items() if not len(inbox)]
    assert not silent, f"nothing on {silent} within {WITHIN} s of the ready line:\n{proc.output()}"
    return max(inbox.times[0] for inbox in inboxes.values()) - ready


def _joint_state_rate(rosnode, topic: str, seconds: float = 3.0) -> tuple:
    """(messages a second, stamp seconds per clock second, the last stamp's age at the end of the window: the
    wall clock then minus the stamp, s) of ``topic`` over ``seconds``."""
    from sensor_msgs.msg import JointState

    probe = rosnode.Probe()
    try:
        inbox = probe.subscribe(JointState, topic)
        assert rosnode.wait_for(lambda: len(inbox) > 10, 10.0), f"no {topic} for a second probe"
        inbox.clear()
        time.sleep(seconds)
        messages, times = inbox.all(), list(inbox.times)
        now = time.time()  # (not after the probe's close, which a loaded machine can make last seconds)
    finally:
        probe.close()
    assert len(messages) > 2, f"{len(messages)} messages on {topic} in {seconds} s"
    stamps = [m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 for m in messages]
    assert all(b > a for a, b in zip(stamps, stamps[1:])), f"{topic}: stamps not increasing (a second publisher?)"
    # the rate from the stamps (arrivals come in bursts on a loaded machine), the pace from the arrivals
    rate = (len(messages) - 1) / (stamps[-1] - stamps[0])
    return rate, (stamps[-1] - stamps[0]) / (times[-1] - times[0]), now - stamps[-1]


def _transforms(inbox, parent: str, child: str) -> list:
    """The transforms ``parent`` -> ``child`` in the TFMessages of ``inbox``, in arrival order."""
    return [t for m in inbox.all() for t in m.transforms if (t.header.frame_id, t.child_frame_id) == (parent, child)]


def _stop_cleanly(proc) -> None:
    code = proc.stop(signal.SIGINT, group=True, timeout=30.0)  # Ctrl-C in the launch's terminal
    assert proc.leftovers == [], f"still running after Ctrl-C: {proc.leftovers}\n{proc.output()}"
    assert code == 0, f"ros2 launch exited with {code}:\n{proc.output()}"
    assert "Traceback" not in proc.output(), proc.output()


def test_the_demo_launch_gives_every_output_and_ends_on_ctrl_c(ros):
    rosnode, probe = ros
    missing = _missing_packages()
    # rviz:=true only where rviz2 is missing (it is then said and left out): no window in a test
    args = ["feasible_set:=torque"] + (["rviz:=true"] if "rviz2" in missing else [])
    inboxes = _subscribe_outputs(rosnode, probe, "", feasible=True)
    proc = demo_launch(rosnode, *args)
    try:
        after = _ready_and_outputs(rosnode, proc, inboxes)
        output = proc.output()
        if missing:
            lines = [line for line in output.splitlines() if "not installed, left out" in line]
            assert len(lines) == 1 and all(p in lines[0] for p in missing), output
        # The demo publisher: the URDF, latched; odom -> base_link at the motion's base pose.
        description = inboxes["/robot_description"].last().data
        assert "<robot" in description and 'name="leg_left_1_joint"' in description
        # /tf carries robot_state_publisher's links too (where it runs): look for the demo's own pair.
        assert rosnode.wait_for(lambda: _transforms(inboxes["/tf"], "odom", "base_link"), 5.0), \
            {(t.header.frame_id, t.child_frame_id) for m in inboxes["/tf"].all() for t in m.transforms}
        transform = _transforms(inboxes["/tf"], "odom", "base_link")[-1]
        assert 0.9 < transform.transform.translation.z < 1.1  # Talos's base above its soles
        # Live and at real time: about 200 joint states a second, stamped with the current time (a probe
        # of its own: the first one, with every output to take, would not keep up with all of them).
        rate, pace, age = _joint_state_rate(rosnode, "/joint_states")
        assert 120.0 < rate < 210.0, f"joint_states at {rate:.0f} Hz (200 expected)"
        assert 0.85 < pace < 1.15, f"the stamps advance {pace:.2f} times as fast as the clock"
        assert abs(age) < 2.0, f"the last joint state's stamp is {age:.2f} s from the wall clock"
        area = inboxes["/comanip/horizontal_area"].last().data
        assert math.isfinite(area) and area > 0.0
        names = {s.name for m in inboxes["/diagnostics"].all() for s in m.status}
        assert "comanip: balance" in names, names
        print(f"every output within {after:.1f} s of the ready line; joint_states at {rate:.0f} Hz, "
              f"stamps at {pace:.3f} x real time")
    finally:
        if proc.alive():
            _stop_cleanly(proc)


def test_the_demo_launch_in_a_namespace_moves_the_publisher_and_the_node(ros):
    rosnode, probe = ros
    inboxes = _subscribe_outputs(rosnode, probe, "/r1", feasible=False)
    proc = demo_launch(rosnode, "namespace:=r1", namespace="/r1")
    try:
        _ready_and_outputs(rosnode, proc, inboxes)
        names = {s.name for m in inboxes["/diagnostics"].all() for s in m.status if "r1/" in s.name}
        assert "r1/comanip: balance" in names, names
        # the shipped diagnostic_aggregator analyzer takes every status of the node, namespaced too
        analyzer = _comanip_analyzer()
        assert all(any(c in name for c in analyzer["contains"]) for name in names), (names, analyzer)
    finally:
        if proc.alive():
            _stop_cleanly(proc)


def test_robot_state_publisher_in_the_demo_gives_every_links_transform(ros):
    """robot_state_publisher on the demo's joint states: every link of the URDF is in TF (moving joints on
    /tf, fixed ones on /tf_static), and a knee's transform is what the model's kinematics give for the
    joint state of its stamp (KDL in robot_state_publisher against Pinocchio here)."""
    rosnode, probe = ros
    if "robot_state_publisher" in _missing_packages():
        message = "robot_state_publisher is not installed (apt install ros-jazzy-robot-state-publisher)"
        pytest.fail(message) if rosnode.REQUIRED else pytest.skip(message)
    import pinocchio as pin
    from sensor_msgs.msg import JointState
    from tf2_msgs.msg import TFMessage

    from comanip_ros.core.robots import PRESETS

    robot = PRESETS["talos"].load()
    links = {f.name for f in robot.model.frames if f.type == pin.FrameType.BODY}
    tf, tf_static = probe.subscribe(TFMessage, "/tf"), probe.subscribe(TFMessage, "/tf_static", rosnode.LATCHED)
    joints = probe.subscribe(JointState, "/joint_states")
    proc = demo_launch(rosnode)
    try:
        def children() -> set:
            return {t.child_frame_id for inbox in (tf, tf_static) for m in inbox.all() for t in m.transforms}

        assert rosnode.wait_for(lambda: links - {"base_link"} <= children() and
                                _transforms(tf, "leg_left_3_link", "leg_left_4_link"), 90.0, period=0.1), \
            f"links not in TF: {sorted(links - {'base_link'} - children())}\n{proc.output()}"
        fixed = {t.child_frame_id for m in tf_static.all() for t in m.transforms}
        assert {"left_sole_link", "right_sole_link", "imu_link"} <= fixed, fixed
        by_stamp = {(m.header.stamp.sec, m.header.stamp.nanosec): m for m in joints.all()}
        knees = [t for t in _transforms(tf, "leg_left_3_link", "leg_left_4_link")
                 if (t.header.stamp.sec, t.header.stamp.nanosec) in by_stamp]
        assert knees, "no knee transform stamped like a joint state the probe received"
        knee = knees[-1]
        state = by_stamp[(knee.header.stamp.sec, knee.header.stamp.nanosec)]
        q = robot.neutral()
        for name, position in zip(state.name, state.position):
            q[robot.joint(name).idx_q] = position
        data = robot.model.createData()
        pin.framesForwardKinematics(robot.model, data, q)
        expected = data.oMf[robot.model.getFrameId("leg_left_3_link")].actInv(
            data.oMf[robot.model.getFrameId("leg_left_4_link")])
        t, r = knee.transform.translation, knee.transform.rotation
        got = pin.XYZQUATToSE3([t.x, t.y, t.z, r.x, r.y, r.z, r.w])
        assert abs(state.position[list(state.name).index("leg_left_4_joint")]) > 0.05  # a bent knee, not zero
        assert pin.log6(expected.actInv(got)).np.tolist() == pytest.approx([0.0] * 6, abs=1e-6)
    finally:
        if proc.alive():
            _stop_cleanly(proc)


@pytest.mark.parametrize("launch_file, bad", [("demo.launch.py", "feasible_set:=bogus"),
                                              ("comanip.launch.py", "params_file")])
def test_a_node_that_cannot_start_ends_the_launch_with_the_reason(ros, launch_file, bad, tmp_path):
    """A bad value for the node (exit code 2) ends the whole launch, the demo's other processes too,
    with the node's error and the launch's reason, rather than leave them running without it."""
    rosnode, _ = ros
    if bad == "params_file":
        params = rosnode.write_params({"feasible_set": "bogus"}, tmp_path)
        bad = f"params_file:={params}"
    proc = rosnode.NodeProcess(how="launch", launch_file=launch_file, launch_args=[bad], directory=tmp_path)
    try:
        code = proc.wait(60.0)
        output = proc.output()
        assert code is not None, f"the launch still runs 60 s after the node failed:\n{output}"
        assert "[comanip] error: feasible_set: must be one of none, torque, friction; got 'bogus'" in output, output
        assert "comanip_node exited with code 2" in output and "ending the launch" in output, output
        assert rosnode.wait_for(lambda: not proc.group_members(), 10.0), proc.group_members()
        assert "Traceback" not in output, output
    finally:
        proc.stop(signal.SIGINT, group=True, timeout=10.0)


def test_show_args_gives_the_parameter_files_path():
    """``--show-args``: the params_file default is a file a user can open, not a substitution's text."""
    import re
    import subprocess

    import rosnode

    rosnode.require_package()
    result = subprocess.run([*rosnode.ros2_command(), "launch", "comanip_ros", "comanip.launch.py", "--show-args"],
                            capture_output=True, text=True, timeout=60)
    assert result.returncode == 0, result.stderr
    default = re.search(r"'params_file':.*?\(default: '([^']*)'\)", result.stdout, re.S)
    assert default, result.stdout
    assert Path(default.group(1)).is_file() and default.group(1).endswith("config/default.yaml"), result.stdout


# --------------------------------------------------------------- the shipped files (no ROS needed)
def _comanip_analyzer() -> dict:
    data = yaml.safe_load((ROOT / "config" / "diagnostic_aggregator.yaml").read_text())
    params = data["analyzers"]["ros__parameters"]
    assert isinstance(params["path"], str) and params["path"]
    analyzer = params["comanip"]
    assert analyzer["type"] == "diagnostic_aggregator/GenericAnalyzer"
    return analyzer


def test_the_diagnostic_analyzer_groups_the_node_statuses_and_nothing_else():
    contains = _comanip_analyzer()["contains"]
    for name in ("comanip: balance", "comanip: model", "r1/comanip: joint_states", "fleet/go2/comanip: friction set"):
        assert any(c in name for c in contains), name
    for name in ("robot_state_publisher: joints", "motors: left knee"):
        assert not any(c in name for c in contains), name


def test_the_rviz_config_shows_the_model_tf_and_markers_in_odom():
    config = yaml.safe_load((ROOT / "rviz" / "comanip.rviz").read_text())
    manager = config["Visualization Manager"]
    assert manager["Global Options"]["Fixed Frame"] == "odom"
    displays = {d["Class"]: d for d in manager["Displays"]}
    model = displays["rviz_default_plugins/RobotModel"]
    assert model["Description Source"] == "Topic" and model["Description Topic"]["Value"] == "/robot_description"
    assert model["Description Topic"]["Durability Policy"] == "Transient Local"
    assert "rviz_default_plugins/TF" in displays
    assert displays["rviz_default_plugins/MarkerArray"]["Topic"]["Value"] == "/comanip/markers"


def test_the_foxglove_layout_names_its_panels_and_topics():
    layout = json.loads((ROOT / "foxglove" / "comanip_layout.json").read_text())
    panels = layout["configById"]

    def leaves(node):
        return [node] if isinstance(node, str) else leaves(node["first"]) + leaves(node["second"])

    assert sorted(leaves(layout["layout"])) == sorted(panels)
    kinds = {panel_id.split("!")[0] for panel_id in panels}
    assert {"3D", "Plot", "DiagnosticSummary"} <= kinds
    three_d = next(v for k, v in panels.items() if k.startswith("3D!"))
    urdf = [layer for layer in three_d["layers"].values() if layer["layerId"] == "foxglove.Urdf"]
    assert urdf and urdf[0]["sourceType"] == "topic" and urdf[0]["topic"] == "/robot_description"
    assert "/comanip/markers" in three_d["topics"]
    plotted = {p["value"] for k, v in panels.items() if k.startswith("Plot!") for p in v["paths"]}
    assert {"/comanip/horizontal_area.data", "/comanip/feasible/guaranteed_acceleration.data"} <= plotted
    assert next(v for k, v in panels.items() if k.startswith("DiagnosticSummary!"))["topicToRender"] == "/diagnostics"
    # ~/metrics' fields by the joint state's stamp: each a field of the package's message
    from comanip_ros.conversion.metrics_message import msg_definition

    fields = {line.split()[1] for line in msg_definition().splitlines()
              if line.strip() and not line.startswith("#") and "=" not in line.split("#")[0]}
    metrics = [p for v in panels.values() for p in v.get("paths", ()) if p["value"].startswith("/comanip/metrics.")]
    assert metrics and all(p["timestampMethod"] == "headerStamp" for p in metrics)
    for p in metrics:
        field = p["value"].split(".", 1)[1].split("[")[0]
        assert field in fields, f"{p['value']}: no field '{field}' in BalanceMetrics"


def test_the_documented_copy_of_the_foxglove_layout_follows_a_namespace(tmp_path):
    """docs/node.md's command, run as written (the package's share folder: this checkout), makes a
    layout whose node topics are all under /r1, the global /diagnostics left as it is."""
    import re
    import subprocess

    text = (ROOT / "docs" / "node.md").read_text()
    block = next(b for b in re.findall(r"```bash\n(.*?)```", text, re.S) if "comanip_layout_r1.json" in b)
    command = block.replace("$(ros2 pkg prefix comanip_ros)/share/comanip_ros/", f"{ROOT}/")
    subprocess.run(["bash", "-euc", command], cwd=tmp_path, check=True, timeout=30)
    original = (ROOT / "foxglove" / "comanip_layout.json").read_text()
    copy = (tmp_path / "comanip_layout_r1.json").read_text()
    json.loads(copy)
    topics = set(re.findall(r'"(/[A-Za-z0-9_/.]+)"', copy))
    node_topics = {t for t in set(re.findall(r'"(/[A-Za-z0-9_/.]+)"', original))
                   if t.startswith(("/comanip/", "/robot_description"))}
    assert node_topics and {f"/r1{t}" for t in node_topics} <= topics
    assert not any(t.startswith(("/comanip/", "/robot_description")) for t in topics), topics
    assert '"/diagnostics"' in copy


if __name__ == "__main__":
    sys.exit(pytest.main([__file__, "-q"]))
