"""The node beside the ROS 2 tools a user runs with it, all for real: a bag played into it with
``ros2 bag play --clock`` on simulated time, its outputs recorded with ``ros2 bag record`` and read
back with rosbags, its statuses grouped by diagnostic_aggregator with the shipped
``config/diagnostic_aggregator.yaml``. Skipped (failed with ``COMANIP_REQUIRE_ROS=1``) where ROS 2
or the tool is missing.

Truth: the played bag's own stamps (read with rosbags), the bag tools' analysis of the same bag
(``analyze_bag``: the same pipeline, fed from the file, no ROS), the aggregator's analyzer rules.
"""

from __future__ import annotations

import csv
import signal
import time
from pathlib import Path

import pytest

from rosnode import ROOT, NodeProcess, Probe, require_ros_package, ros2_command, wait_for  # noqa: I100 - skips first

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus  # noqa: E402
from geometry_msgs.msg import Vector3Stamped  # noqa: E402
from harness.process import ChildProcess  # noqa: E402

#: s of the demo motion in the played bag (the weight shift, the right foot lifted and put back)
BAG_SECONDS = 3.0
RECORDED = ("/comanip/radii", "/comanip/horizontal_area", "/diagnostics")


def _stamp_ns(stamp) -> int:
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def _level(level) -> int:
    """A diagnostic level as a number (rclpy gives a byte: b'\\x02')."""
    return level[0] if isinstance(level, bytes) else int(level)


def _decimal_ns(text: str) -> int:
    """ns of a CSV stamp (exact decimal seconds: a float would round the nanoseconds away)."""
    seconds, _, fraction = text.partition(".")
    return int(seconds) * 1_000_000_000 + int((fraction + "000000000")[:9])


def _joint_state_stamps(bag: Path) -> list:
    """The header stamps (ns) of the bag's /joint_states, in order, read with rosbags."""
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    with Reader(bag) as reader:
        connections = [c for c in reader.connections if c.topic == "/joint_states"]
        return [_stamp_ns(store.deserialize_cdr(raw, c.msgtype).header.stamp)
                for c, _, raw in reader.messages(connections=connections)]


@pytest.fixture(scope="module")
def played(tmp_path_factory):
    """The demo bag (BAG_SECONDS) played with its clock into the node of the shipped Talos file on
    sim time, a probe and ``ros2 bag record`` taking the outputs: (bag, the probe's inboxes, the
    recording, the node's log)."""
    require_ros_package("rosbag2")
    from comanip_ros.bag.demo import write_demo_bag

    tmp = tmp_path_factory.mktemp("played")
    bag = write_demo_bag(tmp / "demo", duration=BAG_SECONDS)
    recording = tmp / "recording"
    probe = Probe()
    node = NodeProcess(ROOT / "config" / "talos.yaml", ros_args=["-p", "use_sim_time:=true"], directory=tmp)
    record = play = None
    try:
        radii = probe.subscribe(Vector3Stamped, "/comanip/radii")
        diagnostics = probe.subscribe(DiagnosticArray, "/diagnostics")
        assert node.wait_output("comanip ready", 90.0), node.output()
        record = ChildProcess([*ros2_command(), "bag", "record", "-s", "mcap", "-o", str(recording), *RECORDED],
                              tmp / "record.log")
        assert wait_for(lambda: all(f"Subscribed to topic '{t}'" in record.output() for t in RECORDED), 30.0,
                        period=0.1), record.output()
        # --delay: the node's subscriptions match the player's publishers before the first message
        play = ChildProcess([*ros2_command(), "bag", "play", str(bag), "--clock", "--delay", "1.0"], tmp / "play.log")
        assert play.wait(BAG_SECONDS + 30.0) == 0, play.output()
        time.sleep(0.5)  # the last outputs on their way
        assert record.stop(signal.SIGINT, timeout=20.0) == 0, record.output()
        yield bag, {"radii": radii, "diagnostics": diagnostics}, recording, node.output()
    finally:
        for child in (play, record):
            if child is not None and child.alive():
                child.stop(signal.SIGINT, group=True, timeout=10.0)
        node.stop(signal.SIGINT, timeout=20.0)
        probe.close()


def test_a_bag_played_with_its_clock_drives_the_node_on_sim_time(played):
    bag, inboxes, _, log = played
    stamps = _joint_state_stamps(bag)
    first, last = stamps[0], stamps[-1]
    # Every evaluation is stamped with a joint state of the bag, in the bag's order, and nearly all came.
    radii = [_stamp_ns(m.header.stamp) for m in inboxes["radii"].all()]
    assert set(radii) <= set(stamps), log
    assert radii == sorted(radii) and len(radii) >= 0.8 * len(stamps), (len(radii), len(stamps), log)
    # The node's own clock is the bag's: the diagnostics (stamped with the node's time) lie in the
    # recording's time span (2023), not at the wall clock's present, and advance with it.
    diagnostics = [_stamp_ns(m.header.stamp) for m in inboxes["diagnostics"].all()]
    assert len(diagnostics) >= 2, log
    assert all(first - 1.5e9 <= d <= last + 1e9 for d in diagnostics), (diagnostics, first, last)
    assert diagnostics[-1] - diagnostics[0] >= 1e9, diagnostics
    assert abs(time.time() - last * 1e-9) > 3600.0  # (the bag's stamps are far from the present)


def test_ros2_bag_record_of_the_outputs_reads_back_with_rosbags(played, tmp_path):
    """The recording's radii equal the bag tools' analysis of the played bag, stamp by stamp."""
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_typestore

    from comanip_ros.bag.analysis import analyze_bag
    from comanip_ros.pipeline import PipelineConfig
    from comanip_ros.pipeline.config import load_parameter_file

    bag, _, recording, log = played
    store = get_typestore(Stores.ROS2_JAZZY)
    with Reader(recording) as reader:
        connections = list(reader.connections)
        counts = {c.topic: c.msgcount for c in connections}
        messages = {topic: [] for topic in RECORDED}
        for c, _, raw in reader.messages():
            messages[c.topic].append(store.deserialize_cdr(raw, c.msgtype))
    assert {c.topic: c.msgtype for c in connections} == {
        "/comanip/radii": "geometry_msgs/msg/Vector3Stamped", "/comanip/horizontal_area": "std_msgs/msg/Float64",
        "/diagnostics": "diagnostic_msgs/msg/DiagnosticArray"}
    assert {t: len(m) for t, m in messages.items()} == counts  # every message the metadata counts was read
    stamps = _joint_state_stamps(bag)
    # (one cycle publishes a radii and an area: the recorder may miss one or two of either)
    assert min(counts["/comanip/radii"], counts["/comanip/horizontal_area"]) >= 0.8 * len(stamps), (counts, log)
    assert any(s.name == "comanip: balance" for m in messages["/diagnostics"] for s in m.status)

    config = PipelineConfig.from_parameters(load_parameter_file(ROOT / "config" / "talos.yaml"))
    analyze_bag(bag, config, tmp_path, figure=False)
    with open(tmp_path / "comanip.csv", newline="") as f:
        truth = {_decimal_ns(row["stamp"]): row for row in csv.DictReader(f) if row["status"] == "ok"}
    compared = 0
    for m in messages["/comanip/radii"]:
        row = truth[_stamp_ns(m.header.stamp)]  # (a KeyError: a stamp the bag tools did not evaluate)
        expected = [float(row[k]) for k in ("r1", "r2", "r3")]
        assert [m.vector.x, m.vector.y, m.vector.z] == pytest.approx(expected, rel=1e-7), row
        compared += 1
    lifted = [row for row in truth.values() if "|" not in row["contacts"]]
    assert lifted, "the played motion has a phase on one foot"  # (both contact states were compared)
    assert compared >= 0.8 * len(stamps)


def test_the_aggregator_groups_the_node_statuses_with_the_shipped_config(tmp_path):
    """diagnostic_aggregator with config/diagnostic_aggregator.yaml: every status of the node (here
    before any input: its "no ... yet" statuses) under Robot/Balance (comanip), at the worst of their
    levels; another node's status elsewhere."""
    require_ros_package("diagnostic_aggregator")
    from harness.talos import talos_parameters

    probe = Probe()
    node = NodeProcess(talos_parameters(["diagnostics_rate=5.0"]), directory=tmp_path)
    aggregator = ChildProcess([*ros2_command(), "run", "diagnostic_aggregator", "aggregator_node", "--ros-args",
                               "--params-file", str(ROOT / "config" / "diagnostic_aggregator.yaml")],
                              tmp_path / "aggregator.log")
    try:
        aggregated = probe.subscribe(DiagnosticArray, "/diagnostics_agg")
        raw = probe.subscribe(DiagnosticArray, "/diagnostics")
        other = probe.publisher(DiagnosticArray, "/diagnostics")
        motor = DiagnosticStatus(level=DiagnosticStatus.OK, name="motors: left knee", message="fine")
        group = "/Robot/Balance (comanip)"

        def names() -> dict:
            last = aggregated.last()
            return {} if last is None else {s.name: s for s in last.status}

        def node_statuses() -> dict:
            return {s.name: s for m in raw.all() for s in m.status if s.name.startswith("comanip: ")}

        assert wait_for(lambda: group in names() and len(node_statuses()) >= 5 and
                        sum(n.startswith(group + "/") for n in names()) >= len(node_statuses()),
                        60.0, lambda: other.publish(DiagnosticArray(status=[motor])), period=0.2), \
            f"{sorted(names())}\n{node.output()}\n{aggregator.output()}"
        children = {n: s for n, s in names().items() if n.startswith(group + "/")}
        mine = node_statuses()
        # each of the node's statuses under the group, by its name (the analyzer keeps it whole)
        assert all(any(n.endswith(name) for n in children) for name in mine), (sorted(children), sorted(mine))
        assert not any("motors" in n for n in children) and any("motors: left knee" in n for n in names())
        levels = [_level(s.level) for s in children.values()]
        group_level = _level(names()[group].level)
        # the aggregator's rule: the worst child's level, STALE counted as ERROR unless every child is stale
        worst = max(levels)
        if worst == _level(DiagnosticStatus.STALE) and min(levels) < worst:
            worst = _level(DiagnosticStatus.ERROR)
        assert group_level == worst > 0, (group_level, levels)  # before any input: not OK
    finally:
        aggregator.stop(signal.SIGINT, group=True, timeout=15.0)
        node.stop(signal.SIGINT, timeout=20.0)
        probe.close()
