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

  <!-- Every module abgs_ros/ imports at run time, at the top or lazily, as its
       rosdep key: ROS packages by name, Python libraries by the keys of
       rosdistro's rosdep/python.yaml. The venv route installs the same from PyPI
       (requirements.txt, locked in requirements.lock). -->

  <!-- ROS 2 -->
  <exec_depend>rclpy</exec_depend>
  <!-- node parameter descriptors and ranges (ros/nodes/node_params.py, replay) -->
  <exec_depend>rcl_interfaces</exec_depend>
  <!-- message types of the topics (ros/transport/contract.py imports them by
       name); their .msg files, builtin_interfaces/Time included, also make the
       MCAP schemas (io/msgdefs.py) -->
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <!-- /diagnostics (io/diagnostics.py) and the 3D view's /markers (io/markers.py) -->
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <!-- share/abgs_ros/config and the .msg files (model/params.py, io/msgdefs.py, launch/) -->
  <exec_depend>ament_index_python</exec_depend>
  <!-- launch/abgs.launch.py (ros2 launch abgs_ros abgs.launch.py) -->
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>

  <!-- Python libraries -->
  <exec_depend>python3-numpy</exec_depend>
  <!-- compiles the per-step physics and slip controller (abgs_ros/jit.py); optional at run time -->
  <exec_depend>python3-numba</exec_depend>
  <!-- params files, bag metadata.yaml (PyYAML) -->
  <exec_depend>python3-yaml</exec_depend>
  <!-- abgs report figures (io/figures.py) -->
  <exec_depend>python3-matplotlib</exec_depend>
  <!-- MCAP bags: io/bag.py imports `mcap`, io/bag_series.py `mcap_ros2`.
       rosdep has no key for `mcap` itself (no python3-mcap, no python3-mcap-pip in
       rosdistro's rosdep/python.yaml) but has `mcap-ros2-support`, a pip key
       (pip: mcap-ros2-support) on Debian, Ubuntu, Fedora and others; that
       distribution requires mcap>=1.6, so this one key brings both. -->
  <exec_depend>mcap-ros2-support</exec_depend>
  <!-- abgs run and replay, live (io/live.py), need the Foxglove SDK (foxglove-sdk on PyPI):
       rosdep has no key for it, so it is a pip dependency (README.md "Watch it live",
       requirements.txt); nothing else imports it. -->

  <!-- tests (test/): pytest; scipy for reference solutions (test_accuracy.py and
       others), python-control for the tuning tests (skipped without it: no rosdep
       key exists for it, so it comes from PyPI only, requirements.txt) -->
  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-scipy</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
