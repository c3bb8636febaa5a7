"""The record of results (comanip_ros/core/metrics.py) against the running node's topics (issue 27).

The node runs for real under ROS 2 (the harness of the node tests); the ROS graph says which topics
it publishes and with which types. Skips without ROS 2; fails with ``COMANIP_REQUIRE_ROS=1``.
"""

from __future__ import annotations

import pytest

from rosnode import NodeProcess, wait_for  # noqa: I100 - skips first

from comanip_ros.core import metrics  # noqa: E402
from comanip_ros.core.feasible_set import FeasibleSet  # noqa: E402

TALOS_URDF = "package://example-robot-data/robots/talos_data/robots/talos_reduced.urdf"
FEET = ("left_sole_link", "right_sole_link")
#: The topics that carry no number of the record, with their types.
NON_METRIC = {"~/metrics": "comanip_ros/msg/BalanceMetrics",  # every metric of a cycle in one message
              "~/markers": "visualization_msgs/msg/MarkerArray", "/diagnostics": "diagnostic_msgs/msg/DiagnosticArray"}


@pytest.mark.parametrize("feasible_set", list(FeasibleSet), ids=str)
def test_the_running_nodes_topics_and_types_are_the_records(probe, feasible_set):
    """The node advertises the topics of its feasible set (``~/feasible/*`` only while one is selected)."""
    params = {"urdf_path": TALOS_URDF, "contacts": list(FEET), "feasible_set": feasible_set.value,
              "contact": {f: {"kind": "surface", "source": "always"} for f in FEET}}
    with NodeProcess(params) as node:
        name = node.name  # "/comanip"

        def published() -> dict:
            found = {}
            try:
                names = probe.node.get_publisher_names_and_types_by_node("comanip", "/")
            except Exception:  # noqa: BLE001 - rclpy's NodeNameNonExistentError: not discovered yet
                return found
            for topic, types in names:
                relative = "~/" + topic[len(name) + 1:] if topic.startswith(name + "/") else topic
                found[relative] = tuple(types)
            return found

        expected = set(metrics.topics(feasible_set)) | set(NON_METRIC)
        assert wait_for(lambda: expected <= set(published()), 30.0), (sorted(published()), node.output())
        topics = {t: ts for t, ts in published().items() if not t.startswith(("/rosout", "/parameter_events"))}
        assert set(topics) == expected
        for topic, types in topics.items():
            assert types == (NON_METRIC.get(topic) or metrics.topic_types()[topic],), topic
