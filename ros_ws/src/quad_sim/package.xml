<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>quad_sim</name>
  <version>0.5.0</version>
  <description>Quadcopter digital twin for path following and collision avoidance: a batched NumPy/Numba simulation core (dynamics, QPMI path, guidance, LIDAR, scenarios, reward, metrics) and the ROS 2 nodes of the twin: sim, path, LIDAR, policy, recorder, replay, report.</description>
  <maintainer email="maintainers@quad-sim.invalid">quad_sim maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <!-- mcap (recording), foxglove-sdk (the live view) and numba (the core's compiled loops)
       come from PyPI (requirements.txt, docker/Dockerfile): rosdep's python3-numba key has no Ubuntu noble
       (Jazzy) entry, so declaring it would break `rosdep install`. -->
  <!-- Trained policies fly through quad_policy (torch and SB3 load only then); the shipped
       one is every entry point's default. -->
  <exec_depend>quad_policy</exec_depend>

  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
