# socialnav live node on TIAGo, ROS 1 (Melodic/Noetic):
#   socialnav live --ros1 --params config/tiago_ros1.yaml
#   roslaunch launch/socialnav.launch            (uses this file by default)
# Every key is optional (the defaults are these values); unknown keys are refused.
profile: tiago-ros1
topics:                                   # role -> topic (the tiago-ros1 profile's, spelled out)
  rgb: /xtion/rgb/image_raw               # over Wi-Fi: /xtion/rgb/image_raw/compressed
  depth: /xtion/depth_registered/image_raw  # real robot 16UC1 mm, simulation 32FC1 m: both read
  camera_info: /xtion/rgb/camera_info
  scan: /scan                             # /scan_raw filtered
  tf: /tf
  tf_static: /tf_static
  goal: /move_base_simple/goal            # RViz's 2D Nav Goal (or set goal: [x, y] in odom)
world_frame: odom                         # the cost map's frame: move_base's local costmap frame
robot_frame: base_footprint
every: 1                                  # run the network on every frame
detector: auto                            # auto, pytorch, openvino, onnx
device: cpu                               # cpu, cuda, cuda:N, auto (cuda when there is a GPU)
imgsz: 640
fast_imgsz: 320
full_every: 4
full_band: true                           # the full size on the far people's rows only (odom's floor at z = 0)
conf: 0.25
laser_people: false                       # people from the base laser too: off, chair legs look like legs
costmap_topic: /social_costmap            # = map_topic in config/move_base_social_costmap.yaml
people_topic: /social_costmap/people
