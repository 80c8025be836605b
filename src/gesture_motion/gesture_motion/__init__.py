"""Motion data shared by the planner and the simulator (ROS-free): joint limits and the limits filter."""
