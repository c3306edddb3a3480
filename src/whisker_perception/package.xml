<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>whisker_perception</name>
  <version>0.1.0</version>
  <description>Perception for whiskered robots: histogram likelihood models and sequential Bayesian perception (Lepora et al. 2012), template and adaptive EM template classifiers (Evans et al. 2010), the decision and template_classifier nodes, and offline train/evaluate tools that read rosbag2 bags.</description>
  <maintainer email="maintainers@whisker-robot.org">Whisker robot maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>whisker_common</exec_depend>
  <exec_depend>whisker_interfaces</exec_depend>
  <exec_depend>whisker_sim</exec_depend>
  <!-- xy_stage.trial.load_records: the template tools read stage-rig trial-record files -->
  <exec_depend>xy_stage</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>
  <exec_depend>python3-rosbags-pip</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
