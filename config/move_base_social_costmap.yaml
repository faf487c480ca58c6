# move_base (ROS 1 navigation, costmap_2d): TIAGo's local costmap with socialnav's social cost map
# as a layer. Load it into move_base's namespace after your own local costmap parameters (it sets
# the local_costmap namespace's keys), e.g. inside move_base's <node>:
#   <rosparam file="/path/to/socialnav/config/move_base_social_costmap.yaml" command="load"/>
# and run the node: roslaunch launch/socialnav.launch
#
# How it fits together. socialnav publishes /social_costmap (nav_msgs/OccupancyGrid, values
# 0..100, no -1) in odom, a 24 m x 24 m grid at 0.2 m/cell centred on the robot, latched, once per
# processed camera frame. It is fed to a costmap_2d::StaticLayer:
#   - In a rolling costmap (rolling_window: true) a StaticLayer does not resize the costmap to the
#     map it gets; each update it looks the map up at this costmap's cells (TF at the latest time;
#     here map frame = global frame = odom), so a grid that moves with the robot and has another
#     resolution (0.2 m here, 0.05 m below) works.
#   - Do not put it in the global costmap: in a non-rolling costmap a StaticLayer resizes the
#     whole costmap to the map it gets.
#   - In costmap_2d (unlike Nav2) trinary_costmap, lethal_cost_threshold, use_maximum,
#     track_unknown_space and unknown_cost_value are the layer's own parameters (social_layer/...).
#   - Graded costs need trinary_costmap: false; with the default (true) every value below
#     lethal_cost_threshold becomes FREE. Value -> cost: v >= lethal_cost_threshold -> LETHAL (254),
#     otherwise v / lethal_cost_threshold * 254; the threshold is clamped to 0..100, so 100
#     (socialnav's highest cost, a person's own cell) is LETHAL, 1..99 graded (50 -> 127).
#   - The layers are combined in the order of plugins. The social layer comes first and
#     use_maximum is true: a StaticLayer in a rolling costmap otherwise overwrites the cells it
#     covers; with use_maximum it keeps the higher cost, and the obstacle layer after it keeps
#     the maximum too (combination_method 1). The inflation layer inflates LETHAL cells, people
#     included, by inflation_radius.
#   - track_unknown_space: false for the social layer (its default is true): socialnav's grid has
#     no unknown cells, and an unknown cell (255) would win every maximum.
#   - The StaticLayer waits for its first map when move_base starts ("Requesting the map...") and
#     costmap_2d only goes on once it has one: start socialnav first, or with move_base; the
#     topic is latched, so the newest map reaches a late subscriber. The node publishes a map for
#     each processed frame only: until the camera delivers frames, move_base waits.
#   - subscribe_to_updates: false: the node publishes whole maps, never map_msgs/OccupancyGridUpdate.
local_costmap:
  global_frame: odom                      # the frame socialnav's grid is in (world_frame: odom)
  robot_base_frame: base_footprint
  update_frequency: 5.0
  publish_frequency: 2.0
  transform_tolerance: 0.3
  rolling_window: true                    # required for a StaticLayer fed a robot-centred grid
  width: 6.0                              # m; socialnav's grid covers 24 m, the window samples it
  height: 6.0
  resolution: 0.05
  robot_radius: 0.275                     # TIAGo's round base
  track_unknown_space: false
  plugins:
    - {name: social_layer, type: "costmap_2d::StaticLayer"}
    - {name: obstacle_layer, type: "costmap_2d::ObstacleLayer"}
    - {name: inflation_layer, type: "costmap_2d::InflationLayer"}
  social_layer:
    enabled: true
    map_topic: /social_costmap            # socialnav's costmap_topic
    subscribe_to_updates: false
    first_map_only: false                 # take every new map (the default)
    trinary_costmap: false                # graded social costs (true: all below 100 -> FREE)
    lethal_cost_threshold: 100            # 100 -> LETHAL, 1..99 graded (clamped to 100 anyway)
    use_maximum: true                     # never lower another layer's cost
    track_unknown_space: false            # (its default is true)
    unknown_cost_value: -1                # the default; never in socialnav's grid
  obstacle_layer:
    enabled: true
    combination_method: 1                 # maximum with the layers before it (the social layer)
    track_unknown_space: false
    footprint_clearing_enabled: true
    max_obstacle_height: 2.0
    observation_sources: scan
    scan:
      topic: /scan
      data_type: LaserScan
      marking: true
      clearing: true
      min_obstacle_height: 0.0
      max_obstacle_height: 2.0
      obstacle_range: 2.5                 # m: the 6 m window's half width
      raytrace_range: 3.0
      inf_is_valid: false
  inflation_layer:
    enabled: true
    inflation_radius: 0.55
    cost_scaling_factor: 3.0
