<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>pgde_generator</name>
  <version>0.1.0</version>
  <description>PGDE offspring generator: DDPM prior over voxel bodies, online rank-normalised preference regressor, confidence-aware guided sampling, generate_offspring service.</description>
  <maintainer email="pgde@example.org">PGDE developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>pgde_interfaces</exec_depend>
  <exec_depend>pgde_core</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-torch</exec_depend>
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
