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

  <!-- the zonotope's compiled kernel (optional: without the headers the numpy code runs) -->
  <build_depend>python3-dev</build_depend>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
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

  <test_depend>python3-pytest</test_depend>
  <test_depend>launch_testing</test_depend>
  <test_depend>launch_testing_ros</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
