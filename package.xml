<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>abgs_ros</name>
  <version>0.1.0</version>
  <description>
    Braking simulator with integrated antilock braking and guided steering (AB-GS):
    plant, wheel-slip controller, steering correction and recorder as rclpy nodes in
    lockstep on a simulated clock; runs are recorded to MCAP and can be replayed,
    reported and compared.
  </description>
  <maintainer email="abgs-maintainers@example.com">abgs_ros maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <!-- compiles the per-step physics and slip controller (abgs_ros/jit.py); optional at run time -->
  <exec_depend>python3-numba</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
