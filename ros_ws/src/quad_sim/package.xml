<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>quad_sim</name>
  <version>0.1.0</version>
  <description>Quadcopter digital twin for path following and collision avoidance: a batched NumPy simulation core (dynamics, QPMI path, guidance, LIDAR, scenarios, reward, metrics).</description>
  <maintainer email="maintainers@quad-sim.invalid">quad_sim maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
