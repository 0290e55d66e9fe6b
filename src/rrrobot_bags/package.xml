<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>rrrobot_bags</name>
  <version>0.1.0</version>
  <description>rosbag2-compatible MCAP bags for RRRobot runs: writer with size and duration splitting, indexed reader with recovery of damaged files.</description>
  <maintainer email="maintainers@rrrobot.invalid">RRRobot maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rrrobot_msgs_py</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-numba</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
