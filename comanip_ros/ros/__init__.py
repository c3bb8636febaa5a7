"""The rclpy shell (needs ROS 2). Importing this package does not import rclpy."""

from __future__ import annotations

import sys
from typing import Optional, Sequence

USAGE = """\
usage: comanip_node [-h] [--ros-args ...]

The CoM dynamic manipulability ellipsoid of a running robot: evaluated on every joint_states message,
published on ~/radii, ~/axes, ~/center, ~/horizontal_area, ~/markers and /diagnostics.

  -h, --help   show this help and exit
  --ros-args   everything after it goes to ROS 2 (rclpy), e.g.
                 --ros-args --params-file my_robot.yaml -r __ns:=/r1 -p feasible_set:=torque

The parameters (robot_description / urdf_path, contacts, weighting, ...) are listed with their
defaults in the package's config/default.yaml; a running node describes them:
ros2 param describe /comanip <name>. Ctrl-C, SIGTERM and SIGHUP end the node with exit code 0;
a bad parameter stops it with one line naming it and exit code 2.
"""


def _own_arguments(argv: Sequence[str]) -> list:
    """The arguments before ``--ros-args`` (after it, everything is rclpy's, up to a lone ``--``)."""
    argv = list(argv)
    return argv[:argv.index("--ros-args")] if "--ros-args" in argv else argv


def main(args: Optional[Sequence[str]] = None) -> int:
    """Entry point of ``comanip_node``: ``-h`` / ``--help`` prints the usage; a clear message where
    ROS 2 is not installed; a Ctrl-C while the node's modules load is a quiet stop."""
    argv = list(sys.argv if args is None else args)
    if any(a in ("-h", "--help") for a in _own_arguments(argv[1:])):
        print(USAGE, end="")
        return 0
    try:
        from .node import main as node_main
    except ImportError as exc:  # rclpy or message packages missing
        print(f"comanip_node needs ROS 2 (rclpy and common_interfaces): {exc}\n"
              "Source your ROS 2 Jazzy installation (source /opt/ros/jazzy/setup.bash) and your workspace.",
              file=sys.stderr)
        return 2
    except KeyboardInterrupt:  # Ctrl-C before the node exists: what Ctrl-C does later, without a traceback
        return stopped()
    return node_main(args)


def stopped() -> int:
    """The node's end on a stop signal: the ``[comanip] stopped`` line (when stderr is still there), 0."""
    try:
        print("[comanip] stopped", file=sys.stderr, flush=True)
    except OSError:  # a killed ros2 launch takes the pipe with it
        pass
    return 0
