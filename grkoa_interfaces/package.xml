<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>grkoa_interfaces</name>
  <version>0.1.0</version>
  <description>
    Interfaces of the grkoa_planner node: the PlanPath action (a start and a goal in, the
    best cost per iteration as feedback, a path and its timed trajectory out).
  </description>
  <maintainer email="dev@grkoa-planner.invalid">grkoa_planner developers</maintainer>
  <license>Apache-2.0</license>

  <buildtool_depend>ament_cmake</buildtool_depend>
  <buildtool_depend>rosidl_default_generators</buildtool_depend>

  <depend>builtin_interfaces</depend>
  <depend>geometry_msgs</depend>
  <depend>nav_msgs</depend>
  <depend>trajectory_msgs</depend>
  <!-- Actions need action_msgs (GoalInfo, GoalStatus) at build and run time. -->
  <depend>action_msgs</depend>

  <exec_depend>rosidl_default_runtime</exec_depend>

  <member_of_group>rosidl_interface_packages</member_of_group>

  <export>
    <build_type>ament_cmake</build_type>
  </export>
</package>
