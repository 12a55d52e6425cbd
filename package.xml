<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>grkoa_planner</name>
  <version>0.1.0</version>
  <description>
    Safe, smooth 3-D trajectories for inspection UAVs over forested, hilly terrain, planned
    with GRKOA (the Gravitational Reconfiguration Kepler Optimization Algorithm), smoothed with
    a cubic B-spline and published as nav_msgs/Path.
  </description>
  <maintainer email="dev@grkoa-planner.invalid">grkoa_planner developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <!-- The ~/plan_path action's interface: grkoa_interfaces/ in this repository. -->
  <exec_depend>grkoa_interfaces</exec_depend>
  <exec_depend>action_msgs</exec_depend>
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-rasterio</exec_depend>
  <!-- numba (setup.py's 'fast' extra) is optional and not listed: rosdep's python3-numba
       key has no rule for Ubuntu 24.04 yet. Without it the pipeline's kernels run in numpy. -->

  <test_depend>ament_copyright</test_depend>
  <test_depend>ament_flake8</test_depend>
  <test_depend>ament_pep257</test_depend>
  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-pytest-timeout</test_depend>
  <test_depend>python3-pytest-xdist</test_depend>
  <test_depend>python3-mypy</test_depend>
  <test_depend>python3-hypothesis</test_depend>
  <!-- Optional at run time (the Dask scheduler option of grkoa-experiment); tested. -->
  <test_depend>python3-distributed</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
