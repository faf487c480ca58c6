# Nominal pose of the Toyota HSR's head RGB-D camera for the recordings in shared/data/real,
# which have no /tf. A level camera 1.0 m above the floor: the recordings show no floor depth
# to estimate it from (`--calib auto` refuses them). Ranges along the floor barely depend on
# it (5 degrees of pitch change a range of 2 m by under 1 cm).
robot_frame: base_footprint
camera_frame: head_rgbd_sensor_rgb_frame
camera_pose:
  xyz: [0.0, 0.0, 1.0]
  rpy_deg: [0.0, 0.0, 0.0]
