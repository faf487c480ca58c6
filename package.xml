<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>socialnav</name>
  <version>0.1.0</version>
  <description>
    Learned social cost maps for human-aware path planning: people seen by the head camera
    (YOLOv8, depth, TF), Kalman tracks and a network give a cost map a planner (Nav2's
    StaticLayer, move_base) adds to its own; queues are joined at their end, groups gone around.
  </description>
  <maintainer email="socialnav@example.org">socialnav developers</maintainer>
  <license>AGPL-3.0-or-later</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>lifecycle_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>tf2_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>launch</exec_depend>
  <!-- the Python dependencies (torch, ultralytics, openvino, ...) come from PyPI:
       pip install -r the project's pyproject.toml (README, "Live on the robot") -->

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
