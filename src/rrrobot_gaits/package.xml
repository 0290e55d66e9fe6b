<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>rrrobot_gaits</name>
  <version>0.1.0</version>
  <description>RRRobot gaits of the paper, PD tracking, the gait controller and keyboard teleop.</description>
  <maintainer email="maintainers@rrrobot.invalid">RRRobot maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rrrobot_msgs_py</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
