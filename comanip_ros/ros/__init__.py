"""The rclpy shell (needs ROS 2). Importing this package does not import rclpy."""


def main(args=None) -> int:
    """Entry point of ``comanip_node``: a clear message where ROS 2 is not installed."""
    try:
        from .node import main as node_main
    except ImportError as exc:  # rclpy or message packages missing
        import sys

        print(f"comanip_node needs ROS 2 (rclpy and common_interfaces): {exc}\n"
              "Source your ROS 2 Jazzy installation (source /opt/ros/jazzy/setup.bash) and your workspace.",
              file=sys.stderr)
        return 2
    return node_main(args)
