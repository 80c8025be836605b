"""Motion data shared by the planner, the model and the simulator (ROS-free): the character's files
(``character``, found through the ament index), joint limits and the limits filter."""
