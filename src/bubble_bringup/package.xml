<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>bubble_bringup</name>
  <version>0.1.0</version>
  <description>Bring-up of the real cell: bridges from the contract's grasp-frame deltas and widths to the arm's and gripper's drivers (absolute target poses, twists, joint trajectories, GripperCommand), the grasp pose and wrench back, and the safety gate (wrench limit, deadman, workspace box, step bound) in front of the arm.</description>
  <maintainer email="bubble-cell@example.org">bubble-cell developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>bubble_msgs_py</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>lifecycle_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>tf2_msgs</exec_depend>
  <!-- the gripper action backends (interfaces/ builds it off the cell) -->
  <exec_depend>control_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <!-- the launch files: they start the perception's, the controller's and the collector's
       nodes too -->
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>rviz2</exec_depend>
  <exec_depend>bubble_perception</exec_depend>
  <exec_depend>bubble_dynamics</exec_depend>
  <exec_depend>bubble_mppi</exec_depend>
  <!-- Nothing from PyPI only: every dependency has a rosdep key. -->

  <test_depend>ament_flake8</test_depend>
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
