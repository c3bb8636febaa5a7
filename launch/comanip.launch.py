"""Launch comanip_node with a robot's parameter file.

    ros2 launch comanip_ros comanip.launch.py params_file:=$(ros2 pkg prefix comanip_ros)/share/comanip_ros/config/talos.yaml
    ros2 launch comanip_ros comanip.launch.py robot:=go2 use_sim_time:=true namespace:=go2
"""

import sys

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution, PythonExpression
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue
from launch_ros.substitutions import FindPackageShare


def generate_launch_description():
    robot = LaunchConfiguration("robot")
    default_params = PathJoinSubstitution(
        [FindPackageShare("comanip_ros"), "config", PythonExpression(["'", robot, "' + '.yaml'"])])
    return LaunchDescription([
        DeclareLaunchArgument("robot", default_value="default",
                              description="parameter file of the package to use: default, talos, go2 or g1"),
        DeclareLaunchArgument("params_file", default_value=default_params,
                              description="the robot's parameter file (overrides 'robot')"),
        DeclareLaunchArgument("use_sim_time", default_value="false",
                              description="use /clock (for ros2 bag play --clock)"),
        DeclareLaunchArgument("namespace", default_value="", description="namespace of the node"),
        Node(
            package="comanip_ros",
            executable="comanip_node",
            name="comanip",
            namespace=LaunchConfiguration("namespace"),
            parameters=[LaunchConfiguration("params_file"),
                        {"use_sim_time": ParameterValue(LaunchConfiguration("use_sim_time"), value_type=bool)}],
            output="screen",
            # a terminal gets rcutils' colours; a log file (launch ... > run.log) gets none
            emulate_tty=sys.stdout.isatty(),
        ),
    ])
