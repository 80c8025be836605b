"""ROS 2 launch file: the 'pipeline' graph of config/graph.yaml.

    ros2 launch gesture_bringup pipeline.launch.py [use_sim_time:=true] [video_path:=out.mp4] [duration_s:=10.0]

The run ends when a node exits (e.g. the simulator after duration_s). In the pip environment (no ros2
launch) the same graph runs with:

    run_graph pipeline [name:=value ...]
"""

from gesture_bringup.graph_launch import graph_launch_description


def generate_launch_description():
    return graph_launch_description("pipeline")
