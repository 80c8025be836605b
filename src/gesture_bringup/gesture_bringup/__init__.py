"""Bringup of the gesture pipeline: the node graph (``config/graph.yaml``), its launchers and installed files.

- ``graph_spec``: the graph file read without ROS (nodes, parameter files, remappings, launch arguments).
- ``graph_launch``: a ``launch`` LaunchDescription built from it (the ``launch/*.launch.py`` files).
- ``run_graph``: the same graph as processes, for the pip environment where ``ros2 launch`` is missing.
- ``share``: where the installed launch, config and character files are (the ament index).
"""
