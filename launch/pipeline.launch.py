"""ROS 2 launch file: the 'pipeline' graph of config/graph.yaml.

    ros2 launch launch/pipeline.launch.py [use_sim_time:=true] [video_path:=out.mp4] [duration_s:=10.0]

In the pip environment (no ros2 launch) the same graph runs with:

    python scripts/run_graph.py pipeline [name:=value ...]
"""

import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from graph_launch import graph_launch_description


def generate_launch_description():
    return graph_launch_description("pipeline")
