<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>comanip_ros</name>
  <version>0.1.0</version>
  <description>
    CoM dynamic manipulability ellipsoid (Azad, Babic, Mistry, ICRA 2017) for legged robots: how well the
    robot can accelerate its centre of mass in every direction, and the horizontal projection that measures
    its balance ability. Live node, rosbag analysis and topic-based monitoring, computed with Pinocchio.
  </description>
  <maintainer email="maintainers@users.noreply.github.com">comanip_ros maintainers</maintainer>
  <license>BSD-3-Clause</license>

  <!-- colcon builds it with CMake (CMakeLists.txt): the interfaces (msg/, srv/), the Python package, the
       zonotope's compiled kernel (a Python extension: Python's headers) -->
  <buildtool_depend>ament_cmake</buildtool_depend>
  <buildtool_depend>ament_cmake_python</buildtool_depend>
  <buildtool_depend>rosidl_default_generators</buildtool_depend>
  <build_depend>python3-dev</build_depend>

  <!-- the interfaces' fields, and the node's messages -->
  <depend>builtin_interfaces</depend>
  <depend>std_msgs</depend>
  <depend>sensor_msgs</depend>
  <depend>geometry_msgs</depend>
  <exec_depend>rosidl_default_runtime</exec_depend>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <!-- the demo publisher's odom -> base_link transform -->
  <exec_depend>tf2_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <!-- the bag tools (comanip analyze, demo, figures); rosbags itself is not a rosdep key: pip -->
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>
  <exec_depend>pinocchio</exec_depend>
  <exec_depend>eigenpy</exec_depend>
  <!-- the shipped parameter files load their URDFs from package://example-robot-data/... at run time -->
  <exec_depend>example-robot-data</exec_depend>

  <test_depend>ament_cmake_pytest</test_depend>
  <test_depend>python3-pytest</test_depend>
  <test_depend>launch_testing</test_depend>
  <test_depend>launch_testing_ros</test_depend>

  <member_of_group>rosidl_interface_packages</member_of_group>

  <export>
    <build_type>ament_cmake</build_type>
  </export>
</package>
