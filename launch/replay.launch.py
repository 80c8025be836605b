"""ROS 2 launch file: the 'replay' graph of config/graph.yaml (a bag through model, planner, simulator).

    ros2 launch gesture_bringup replay.launch.py bag:=recorded_bag bag_output:=replayed_bag exit_when_done:=true

The run ends after the bag's last message (exit_when_done). The player replays only the syllables
(replay_topics). In the pip environment (no ros2 launch) the same graph runs with:

    run_graph replay bag:=recorded_bag bag_output:=replayed_bag exit_when_done:=true

The bag's message stamps must be on the present wall clock (a bag recorded now, or one moved to the
present as `bash scripts/demo.sh --bag BAG` does). `publish_clock:=true use_sim_time:=true` puts model,
planner and recorder on the bag's time instead, but the real-time simulator paces itself by the wall
clock and cannot follow it (docs/demo.md).
"""

from gesture_bringup.graph_launch import graph_launch_description


def generate_launch_description():
    return graph_launch_description("replay")
