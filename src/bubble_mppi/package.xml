<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>bubble_mppi</name>
  <version>0.1.0</version>
  <description>MPPI control through the membrane dynamics: task costs, the controller node, offline replay of recorded bags and the protocols' scoring.</description>
  <maintainer email="bubble-cell@example.org">bubble-cell developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>bubble_msgs_py</exec_depend>
  <exec_depend>bubble_perception</exec_depend>
  <exec_depend>bubble_dynamics</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-opencv</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <!-- From PyPI, pinned in the repository's requirements-cell.txt (on the cell) and
       requirements.txt (no rosdep keys): torch. -->

  <test_depend>ament_flake8</test_depend>
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
