<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>control_msgs</name>
  <!-- nominal: a release of the jazzy line; the definitions are what the build takes -->
  <version>5.3.0</version>
  <description>
    control_msgs, reduced to the gripper command message and the GripperCommand and
    ParallelGripperCommand actions, from the jazzy branch of ros-controls/control_msgs,
    built here from their definitions because PyPI has no wheel of them (bubble-cell).
  </description>
  <maintainer email="bubble-cell@example.org">bubble-cell developers</maintainer>
  <license>BSD-3-Clause</license>
  <author email="sglaser@willowgarage.com">Stuart Glaser</author>

  <url type="website">https://github.com/ros-controls/control_msgs</url>

  <buildtool_depend>ament_cmake</buildtool_depend>
  <buildtool_depend>rosidl_default_generators</buildtool_depend>

  <depend>action_msgs</depend>
  <depend>builtin_interfaces</depend>
  <depend>sensor_msgs</depend>
  <depend>std_msgs</depend>

  <exec_depend>rosidl_default_runtime</exec_depend>

  <member_of_group>rosidl_interface_packages</member_of_group>

  <export>
    <build_type>ament_cmake</build_type>
  </export>
</package>
