# socialnav live node on TIAGo, ROS 2 (Humble):
#   socialnav live --ros2 --params config/tiago_ros2.yaml
#   ros2 launch launch/socialnav.launch.py       (uses this file by default)
# Every key is optional; unknown keys are refused. On ROS 2 the same names are also ROS
# parameters of the node (... --ros-args -p imgsz:=320).
profile: tiago-ros2
topics:                                   # role -> topic (the tiago-ros2 profile's, spelled out)
  rgb: /head_front_camera/rgb/image_raw
  depth: /head_front_camera/depth_registered/image_raw
  camera_info: /head_front_camera/rgb/camera_info
  scan: /scan
  tf: /tf
  tf_static: /tf_static
  goal: /goal_pose                        # RViz 2's Nav2 Goal (or set goal: [x, y] in odom)
world_frame: odom                         # the cost map's frame: Nav2's local costmap frame
robot_frame: base_footprint
every: 1
detector: auto                            # auto, pytorch, openvino, onnx
device: cpu                               # cpu, cuda, cuda:N, auto (cuda when there is a GPU)
imgsz: 640
fast_imgsz: 320
full_every: 4
full_band: true                           # the full size on the far people's rows only (odom's floor at z = 0)
conf: 0.25
laser_people: false                       # people from the base laser too: off, chair legs look like legs
costmap_topic: /social_costmap            # = social_layer.map_topic in config/nav2_social_costmap.yaml
people_topic: /social_costmap/people
