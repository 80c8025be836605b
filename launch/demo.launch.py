"""ROS 2 launch file: the 'demo' graph of config/graph.yaml (the pipeline plus a bag recorder).

    ros2 launch gesture_bringup demo.launch.py audio_file:=speech.wav exit_when_done:=true bag_output:=out_bag \
        audio_wait_for_subscribers:=2

The run ends when the prosody node has published the file's last syllable (exit_when_done). In the pip
environment (no ros2 launch) the same graph runs with:

    run_graph demo audio_file:=speech.wav exit_when_done:=true bag_output:=out_bag

`bash scripts/demo.sh` runs this graph and renders the video and plot from the bag (docs/demo.md).
"""

from gesture_bringup.graph_launch import graph_launch_description


def generate_launch_description():
    return graph_launch_description("demo")
