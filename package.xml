<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>vcable_ros</name>
  <version>0.1.0</version>
  <description>
    Drives a V-shaped cable-driven parallel mechanism along an elliptical
    trajectory (Wu et al., Machines 2023, 11, 710): phase trajectory, analytic
    cable inverse kinematics with winch limits, screw-theory mobility check,
    bag recording and validation.
  </description>
  <maintainer email="maintainers@vcable-ros.invalid">vcable_ros maintainers</maintainer>
  <license>Apache-2.0</license>

  <!-- Every package vcable_ros/ and launch/ import (test/test_package_xml.py checks it). -->
  <!-- 7.1.4: the EventsExecutor (nodes/common.make_executor) -->
  <exec_depend version_gte="7.1.4">rclpy</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <!-- Not imported: `ros2 launch vcable_ros vcable.launch.py` (README) needs the command. -->
  <exec_depend>ros2launch</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <!-- A pip-only rosdep key (rosdistro rosdep/python.yaml): README, "Packaging". -->
  <exec_depend>python3-rosbags-pip</exec_depend>
  <!-- Pip-only too; brings `mcap`, which vcable_record writes its MCAP files with. -->
  <exec_depend>mcap-ros2-support</exec_depend>

  <!-- pytest and every plugin pytest.ini relies on (test/test_package_xml.py checks it). -->
  <test_depend>python3-pytest</test_depend>
  <!-- pytest.ini: timeout = 300 -->
  <test_depend>python3-pytest-timeout</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
