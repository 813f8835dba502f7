<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>tf2_msgs</name>
  <!-- nominal: a release of the jazzy line; the definitions are what the build takes -->
  <version>0.36.0</version>
  <description>
    tf2_msgs: the messages, service and action of tf2, from the jazzy branch of ros2/geometry2,
    built here from their definitions because PyPI has no wheel of them (bubble-cell).
  </description>
  <maintainer email="bubble-cell@example.org">bubble-cell developers</maintainer>
  <license>BSD</license>
  <author>Eitan Marder-Eppstein</author>

  <url type="website">https://github.com/ros2/geometry2</url>

  <buildtool_depend>ament_cmake</buildtool_depend>
  <buildtool_depend>rosidl_default_generators</buildtool_depend>

  <depend>action_msgs</depend>
  <depend>builtin_interfaces</depend>
  <depend>geometry_msgs</depend>

  <exec_depend>rosidl_default_runtime</exec_depend>

  <member_of_group>rosidl_interface_packages</member_of_group>

  <export>
    <build_type>ament_cmake</build_type>
  </export>
</package>
