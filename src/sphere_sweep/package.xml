<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>sphere_sweep</name>
  <version>0.1.0</version>
  <description>Robustness studies of the sphere stack (pure Python): a study file of distributions and planner settings, its cases through the planner's goal executor and the simulator on Dask distributed, one Parquet row per case, resumable, and a report.</description>
  <maintainer email="maintainers@sphere-stack.invalid">Sphere stack maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>sphere_common</exec_depend>
  <exec_depend>sphere_control</exec_depend>
  <exec_depend>sphere_sim</exec_depend>
  <exec_depend>sphere_log</exec_depend>
  <exec_depend>sphere_harness</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <!-- PyPI: dask[distributed], pyarrow (pinned in the repository's requirements.txt) -->
  <exec_depend>python3-dask</exec_depend>
  <exec_depend>python3-distributed</exec_depend>
  <exec_depend>python3-pyarrow</exec_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
