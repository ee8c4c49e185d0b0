<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>pgde_bench</name>
  <version>0.1.0</version>
  <description>PGDE's experiments: the paper benchmark (presets, tables, plots, statistics, on-ROS pool), the run diagnostics, the ROS and picture cost benches, and the simulator's fidelity studies against EvoGym.</description>
  <maintainer email="pgde@example.org">PGDE developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>pgde_interfaces</exec_depend>
  <exec_depend>pgde_core</exec_depend>
  <!-- the runs it makes: the loop and its recording, the simulator, the generator -->
  <exec_depend>pgde_evolver</exec_depend>
  <exec_depend>pgde_evaluator</exec_depend>
  <exec_depend>pgde_generator</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
