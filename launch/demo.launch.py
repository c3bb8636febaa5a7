"""See comanip_node work without a robot: the demo's Talos motion played live, the node on it.

    ros2 launch comanip_ros demo.launch.py
    ros2 launch comanip_ros demo.launch.py rviz:=true feasible_set:=torque
    ros2 launch comanip_ros demo.launch.py namespace:=r1

Starts ``comanip_demo_publisher`` (Talos shifting its weight and lifting a foot, looped at real time:
``joint_states``, ``left_ankle_ft``, ``right_ankle_ft``, ``base_imu``, ``robot_description``, and
odom -> base_link on ``/tf``), ``comanip_node`` with the package's ``config/talos.yaml``, and, where
they are installed, robot_state_publisher (the links' transforms) and, with ``rviz:=true``, RViz 2 with
``rviz/comanip.rviz``. What is not installed is said in one line and left out.
"""

import os
import sys

from ament_index_python.packages import PackageNotFoundError, get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, LogInfo, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from comanip_ros.pipeline.config import FEASIBLE_SETS, launch_argument_default
from comanip_ros.ros.launch_actions import end_launch_when_it_fails

PACKAGE = "comanip_ros"


def _installed(package: str) -> bool:
    try:
        get_package_share_directory(package)
        return True
    except (PackageNotFoundError, ValueError):
        return False


def _flag(text: str) -> bool:
    return text.strip().lower() in ("true", "1", "yes", "on")


def _setup(context):
    namespace = LaunchConfiguration("namespace").perform(context).strip().strip("/")
    feasible_set = LaunchConfiguration("feasible_set").perform(context)
    rviz = _flag(LaunchConfiguration("rviz").perform(context))
    share = get_package_share_directory(PACKAGE)
    actions, missing = [], []
    tty = sys.stdout.isatty()  # a terminal gets rcutils' colours; a log file (launch ... > run.log) gets none

    actions.append(Node(package=PACKAGE, executable="comanip_demo_publisher", name="comanip_demo",
                        namespace=namespace, output="screen", emulate_tty=tty))
    node = Node(package=PACKAGE, executable="comanip_node", name="comanip", namespace=namespace,
                parameters=[os.path.join(share, "config", "talos.yaml"), {"feasible_set": feasible_set}],
                output="screen", emulate_tty=tty)
    actions += [node, end_launch_when_it_fails(node, "comanip_node")]  # (feasible_set:=bogus: all end)

    if _installed("robot_state_publisher"):
        from comanip_ros.core.robots import PRESETS  # (pinocchio: only where it is needed)

        urdf = PRESETS["talos"].urdf_path().read_text()
        actions.append(Node(package="robot_state_publisher", executable="robot_state_publisher",
                            name="robot_state_publisher", namespace=namespace,
                            parameters=[{"robot_description": urdf}], output="screen"))
    else:
        missing.append("robot_state_publisher (the links' transforms)")

    if rviz:
        if _installed("rviz2"):
            # The config names absolute topics (/robot_description, /comanip/markers): in a namespace
            # they are remapped to the namespaced ones.
            remappings = []
            if namespace:
                remappings = [("/robot_description", f"/{namespace}/robot_description"),
                              ("/comanip/markers", f"/{namespace}/comanip/markers")]
            actions.append(Node(package="rviz2", executable="rviz2", name="rviz2", namespace=namespace,
                                arguments=["-d", os.path.join(share, "rviz", "comanip.rviz")],
                                remappings=remappings, output="screen"))
        else:
            missing.append("rviz2")

    if missing:
        actions.insert(0, LogInfo(msg=f"comanip demo: not installed, left out: {', '.join(missing)}; "
                                      "the demo publisher and comanip_node run"))
    return actions


def generate_launch_description():
    return LaunchDescription([
        DeclareLaunchArgument("rviz", default_value="false", description="start RViz 2 with rviz/comanip.rviz"),
        DeclareLaunchArgument("feasible_set", default_value=launch_argument_default("feasible_set"),
                              description=f"comanip_node's feasible_set: {', '.join(FEASIBLE_SETS)}"),
        DeclareLaunchArgument("namespace", default_value="",
                              description="namespace of the demo publisher, the node (and robot_state_publisher)"),
        OpaqueFunction(function=_setup),
    ])
