<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>rrrobot_bringup</name>
  <version>0.1.0</version>
  <description>The rrrobot command line: launch, simulate, record, play, info, teleop, figures.</description>
  <maintainer email="maintainers@rrrobot.invalid">RRRobot maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rrrobot_msgs_py</exec_depend>
  <exec_depend>rrrobot_bags</exec_depend>
  <exec_depend>rrrobot_sim</exec_depend>
  <exec_depend>rrrobot_gaits</exec_depend>
  <exec_depend>rrrobot_estimator</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-numba</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
