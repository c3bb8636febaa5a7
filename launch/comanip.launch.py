"""Launch comanip_node with a robot's parameter file.

    ros2 launch comanip_ros comanip.launch.py robot:=talos
    ros2 launch comanip_ros comanip.launch.py params_file:=$PWD/my_robot.yaml use_sim_time:=true namespace:=r1

The launch ends, with the reason, when the node cannot start (a bad parameter: it exits with code 2).
"""

import os
import sys

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from comanip_ros.ros.launch_actions import end_launch_when_it_fails

PACKAGE = "comanip_ros"


def _config_dir() -> str:
    return os.path.join(get_package_share_directory(PACKAGE), "config")


def _robots() -> list:
    """The robots of the package's parameter files (config/<robot>.yaml; not the aggregator's)."""
    return sorted(name[:-5] for name in os.listdir(_config_dir())
                  if name.endswith(".yaml") and name != "diagnostic_aggregator.yaml")


def _robot_file(robot: str) -> str:
    return os.path.join(_config_dir(), f"{robot}.yaml")


def _setup(context):
    robot = LaunchConfiguration("robot").perform(context)
    params_file = LaunchConfiguration("params_file").perform(context)
    if params_file in ("", _robot_file("default")):  # none given (the default): the robot's file of the package
        if robot not in _robots():
            raise RuntimeError(f"robot:={robot}: the package has no config/{robot}.yaml "
                               f"(robots: {', '.join(_robots())}); or give params_file:=<your file>")
        params_file = _robot_file(robot)
    use_sim_time = LaunchConfiguration("use_sim_time").perform(context).strip().lower() in ("true", "1", "yes", "on")
    node = Node(
        package=PACKAGE,
        executable="comanip_node",
        name="comanip",
        namespace=LaunchConfiguration("namespace").perform(context),
        parameters=[params_file, {"use_sim_time": use_sim_time}],
        output="screen",
        # a terminal gets rcutils' colours; a log file (launch ... > run.log) gets none
        emulate_tty=sys.stdout.isatty(),
    )
    return [node, end_launch_when_it_fails(node, "comanip_node")]


def generate_launch_description():
    return LaunchDescription([
        DeclareLaunchArgument("robot", default_value="default",
                              description=f"parameter file of the package to use: {', '.join(_robots())} "
                                          f"(the files in {_config_dir()})"),
        DeclareLaunchArgument("params_file", default_value=_robot_file("default"),
                              description="the robot's parameter file (overrides 'robot'; by default the "
                                          "package's file of 'robot', config/<robot>.yaml)"),
        DeclareLaunchArgument("use_sim_time", default_value="false",
                              description="use /clock (for ros2 bag play --clock)"),
        DeclareLaunchArgument("namespace", default_value="", description="namespace of the node"),
        OpaqueFunction(function=_setup),
    ])
