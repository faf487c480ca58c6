"""costmap: social grid, scenes and labels, networks, training, planner and evaluation."""
