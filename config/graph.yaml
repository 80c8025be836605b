# The node graph of the pipeline: the single description that both launch paths read.
#   - launch/*.launch.py turn it into launch_ros.actions.Node actions (ROS 2 from apt: `ros2 launch`);
#   - scripts/run_graph.py starts the same executables as processes with --ros-args (pip environment).
# Paths are relative to the repository root. Topic names: nodes use relative defaults
# ("syllables", "horizon", ...); the graph remaps them onto the pipeline's global names.
format_version: 1

nodes:
  prosody_audio:
    package: prosody_audio
    executable: prosody_node
    params_file: config/prosody_audio.yaml
    remappings:
      syllables: /speech/syllables
  gesture_model:
    package: gesture_model
    executable: gesture_model_node
    params_file: config/gesture_model.yaml
    remappings:
      syllables: /speech/syllables
      horizon: /gesture/horizon
  motion_planner:
    package: motion_planner
    executable: motion_planner_node
    params_file: config/motion_planner.yaml
    remappings:
      horizon: /gesture/horizon
      joint_trajectory: /joint_trajectory
  simulator:
    package: gesture_sim
    executable: simulator_node
    params_file: config/simulator.yaml
    remappings:
      joint_trajectory: /joint_trajectory
      joint_states: /joint_states

# Launch arguments: name -> default, type, and the node parameters it sets ("*" = every node).
arguments:
  use_sim_time:
    default: "false"
    type: bool
    description: Use /clock (published by the simulator in headless_fast mode) as every node's time.
    sets: {"*": use_sim_time}
  video_path:
    default: ""
    type: str
    description: MP4 the simulator writes (empty for none).
    sets: {simulator: video_path}
  duration_s:
    default: "0.0"
    type: float
    description: Simulated seconds after which the simulator stops (0 runs until shut down).
    sets: {simulator: duration_s}

graphs:
  # Nodes are added to a graph once their executable exists (see the README's status table).
  sim: [simulator]
  pipeline: [simulator]
