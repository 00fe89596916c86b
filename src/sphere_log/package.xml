<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>sphere_log</name>
  <version>0.1.0</version>
  <description>Recorder and replay of rosbag2-compatible MCAP bags, and plots of plans, runs and bags.</description>
  <maintainer email="maintainers@sphere-stack.invalid">Sphere stack maintainers</maintainer>
  <license>Apache-2.0</license>

  <!-- the C receive path (_rawio) compiles against rcl's headers and links rcl, rmw, rcutils -->
  <build_depend>rcl</build_depend>
  <build_depend>rmw</build_depend>
  <build_depend>rcutils</build_depend>
  <exec_depend>rcl</exec_depend>
  <exec_depend>sphere_common</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>python3-zstandard</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
