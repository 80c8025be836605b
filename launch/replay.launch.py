"""ROS 2 launch file: the 'replay' graph of config/graph.yaml (a bag through model, planner, simulator).

    ros2 launch launch/replay.launch.py bag:=recorded_bag use_sim_time:=true publish_clock:=true \
        bag_output:=replayed_bag

In the pip environment (no ros2 launch) the same graph runs with:

    python scripts/run_graph.py replay bag:=recorded_bag use_sim_time:=true publish_clock:=true \
        bag_output:=replayed_bag --until bag_player
"""

import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from graph_launch import graph_launch_description


def generate_launch_description():
    return graph_launch_description("replay")
