<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>touchsdf_perception</name>
  <version>0.1.0</version>
  <description>Tactile CNN (TouchSDF Table 1) turning penetration maps into local surface patches; training; perception_node.</description>
  <maintainer email="touchsdf-ros@example.com">touchsdf-ros developers</maintainer>
  <license>BSD-3-Clause</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>touchsdf_msgs</exec_depend>
  <exec_depend>touchsdf_common</exec_depend>
  <exec_depend>touchsdf_objects</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <!-- from PyPI on a full ROS install: pip install torch -->
  <!-- from PyPI on a full ROS install: pip install tqdm -->

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
