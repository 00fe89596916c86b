<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>sphere_viz</name>
  <version>0.1.0</version>
  <description>Live view: a Foxglove WebSocket bridge that relays every topic raw and draws the ball, its plan and its rotors as a 3D scene.</description>
  <maintainer email="maintainers@sphere-stack.invalid">Sphere stack maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>sphere_common</exec_depend>
  <exec_depend>sphere_log</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <!-- the Foxglove SDK (WebSocket server) is on PyPI as foxglove-sdk, not in rosdep -->

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
