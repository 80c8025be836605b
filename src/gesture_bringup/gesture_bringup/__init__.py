"""Bringup of the gesture pipeline: the node graph (``config/graph.yaml``), its launchers and the demo.

- ``graph_spec``: the graph file read without ROS (nodes, parameter files, remappings, inputs, launch
  arguments), found where this package installs it (``share/gesture_bringup/config``, the ament index).
- ``graph_launch``: a ``launch`` LaunchDescription built from it (the ``launch/*.launch.py`` files).
- ``run_graph``: the same graph as processes, for the pip environment where ``ros2 launch`` is missing,
  with readiness read from the ROS graph.
- ``demo``: the one-command demo on run_graph (``scripts/demo.sh``); ``run_analysis`` reads its bag,
  ``plot_run`` plots it, ``make_utterance`` makes the project's own speech.
"""
