"""ROS 2 launch file: the 'sim' graph of config/graph.yaml.

    ros2 launch gesture_bringup sim.launch.py [use_sim_time:=true] [video_path:=out.mp4] [duration_s:=10.0]

The run ends when a node exits (e.g. the simulator after duration_s). In the pip environment (no ros2
launch) the same graph runs with:

    run_graph sim [name:=value ...]
"""

from gesture_bringup.graph_launch import graph_launch_description


def generate_launch_description():
    return graph_launch_description("sim")
