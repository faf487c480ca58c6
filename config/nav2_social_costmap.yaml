# Nav2 (ROS 2 Humble and later): TIAGo's local costmap with socialnav's social cost map as a layer.
# Merge into your Nav2 params file (it replaces the local_costmap section), e.g.
#   ros2 launch nav2_bringup navigation_launch.py params_file:=my_nav2_params.yaml
# and run the node: ros2 launch launch/socialnav.launch.py
#
# How it fits together. socialnav publishes /social_costmap (nav_msgs/OccupancyGrid, values
# 0..100, no -1) in odom, a 24 m x 24 m grid at 0.2 m/cell centred on the robot, once per processed
# camera frame, transient-local (latched). It is fed to a StaticLayer:
#   - In a rolling costmap (rolling_window: true) a StaticLayer does not resize the costmap to the
#     map it gets; each update it looks the map up cell by cell at this costmap's cells (through
#     TF, at the latest time; here map frame = global frame = odom), so a grid that moves with the
#     robot and has another resolution (0.2 m here, 0.05 m below) works. Each new map logs
#     "StaticLayer: Resizing static layer to 120 X 120" (its origin moved): harmless.
#   - Do not feed it to the global costmap: in a non-rolling costmap a StaticLayer resizes the
#     whole costmap to the map it gets (use Nav2's KeepoutFilter for a global social mask).
#   - Graded costs need trinary_costmap: false. With the default (true) every value below
#     lethal_cost_threshold becomes FREE, and the social map collapses to "lethal or nothing".
#   - StaticLayer reads trinary_costmap, lethal_cost_threshold, use_maximum, track_unknown_space
#     and unknown_cost_value from the costmap (these keys), not from the layer's own namespace.
#   - StaticLayer's value -> cost rule: v == unknown_cost_value -> unknown (or free without
#     track_unknown_space); v >= lethal_cost_threshold -> LETHAL (254); otherwise, with
#     trinary_costmap false, v / lethal_cost_threshold * 254. Nav2 clamps the threshold to 0..100,
#     so 100 (socialnav's highest cost, a person's own cell) is LETHAL and 1..99 are graded:
#     50 -> 127, 98 -> 248. (Newer Nav2, with the costmap parameter inscribed_obstacle_cost_value,
#     default 99, reads 99 as INSCRIBED, 253: still between 98 and 100, so the order holds.)
#   - The layers are combined in the order of plugins. The social layer comes first and
#     use_maximum is true: a StaticLayer in a rolling costmap otherwise overwrites the cells it
#     covers (that would erase obstacles from a layer before it); with use_maximum it keeps the
#     higher cost, and the voxel layer after it also keeps the maximum (combination_method 1).
#     The inflation layer inflates LETHAL cells, people included, by inflation_radius.
#   - map_subscribe_transient_local: true matches the node's latched publisher, so a costmap
#     started after the node still gets the newest map. subscribe_to_updates: false: the node
#     publishes whole maps, never map_msgs/OccupancyGridUpdate on /social_costmap_updates.
local_costmap:
  local_costmap:
    ros__parameters:
      use_sim_time: false
      update_frequency: 5.0
      publish_frequency: 2.0
      global_frame: odom                  # the frame socialnav's grid is in (world_frame: odom)
      robot_base_frame: base_footprint
      rolling_window: true                # required for a StaticLayer fed a robot-centred grid
      width: 6                            # m; socialnav's grid covers 24 m, the window samples it
      height: 6
      resolution: 0.05
      robot_radius: 0.275                 # TIAGo's round base
      transform_tolerance: 0.3
      track_unknown_space: false          # socialnav's grid has no unknown cells
      trinary_costmap: false              # graded social costs (true: all below 100 -> FREE)
      lethal_cost_threshold: 100          # 100 -> LETHAL, 1..99 -> graded (Nav2 caps it at 100)
      use_maximum: true                   # the social layer never lowers another layer's cost
      unknown_cost_value: 255             # (the default: -1 as a byte; never in socialnav's grid)
      always_send_full_costmap: true
      plugins: ["social_layer", "voxel_layer", "inflation_layer"]
      social_layer:
        plugin: nav2_costmap_2d::StaticLayer
        enabled: true
        map_topic: /social_costmap        # socialnav's costmap_topic
        map_subscribe_transient_local: true
        subscribe_to_updates: false
        footprint_clearing_enabled: false # keep people's cost under the robot's footprint too
      voxel_layer:
        plugin: nav2_costmap_2d::VoxelLayer
        enabled: true
        publish_voxel_map: false
        origin_z: 0.0
        z_resolution: 0.05
        z_voxels: 16
        max_obstacle_height: 2.0
        mark_threshold: 0
        combination_method: 1             # maximum with the layers before it (the social layer)
        observation_sources: scan
        scan:
          topic: /scan
          data_type: LaserScan
          max_obstacle_height: 2.0
          marking: true
          clearing: true
          obstacle_max_range: 2.5         # m: the 6 m window's half width
          obstacle_min_range: 0.0
          raytrace_max_range: 3.0
          raytrace_min_range: 0.0
      inflation_layer:
        plugin: nav2_costmap_2d::InflationLayer
        inflation_radius: 0.55
        cost_scaling_factor: 3.0
