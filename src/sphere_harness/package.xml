<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>sphere_harness</name>
  <version>0.1.0</version>
  <description>Scenarios and harnesses shared by the tests, benchmarks and demo of the sphere stack (pure Python): the robots of config/, the closed-loop robustness scenarios, the paper's slalom from its closed form, process helpers.</description>
  <maintainer email="maintainers@sphere-stack.invalid">Sphere stack maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>sphere_common</exec_depend>
  <exec_depend>sphere_control</exec_depend>
  <exec_depend>sphere_sim</exec_depend>
  <exec_depend>sphere_log</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <!-- the Foxglove client of the live-view tests and benchmark (PyPI: websockets) -->
  <exec_depend>python3-websockets</exec_depend>
  <exec_depend>python3-protobuf</exec_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
