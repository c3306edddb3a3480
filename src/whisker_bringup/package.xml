<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>whisker_bringup</name>
  <version>0.1.0</version>
  <description>Bring-up of the whiskered-robot stack: launch files, parameters, rosbag2-compatible MCAP recorder and player, the demo and the experiment runners of Lepora et al. 2012 and Evans et al. 2010.</description>
  <maintainer email="maintainers@whisker-robot.org">Whisker robot maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>whisker_common</exec_depend>
  <exec_depend>whisker_interfaces</exec_depend>
  <exec_depend>whisker_sim</exec_depend>
  <exec_depend>xy_stage</exec_depend>
  <exec_depend>whisker_perception</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <!-- viewer_bridge: the Foxglove SDK (PyPI foxglove-sdk, pinned in requirements/tools.txt) -->
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>python3-yaml</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
