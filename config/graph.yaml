# The node graph of the pipeline: the single description that both launch paths read.
#   - launch/*.launch.py turn it into launch_ros.actions.Node actions (`ros2 launch gesture_bringup ...`);
#   - run_graph (scripts/run_graph.py) starts the same executables as processes with --ros-args (pip environment).
# gesture_bringup installs this file and the parameter files to share/gesture_bringup/config; params_file
# paths are relative to the folder above this file's (the share directory, or the repository root).
# Topic names: nodes use relative defaults ("syllables", "horizon", ...); the graph remaps them onto the
# pipeline's global names. A node's `inputs` are the topics it subscribes to once it is ready to work (model,
# library or simulation loaded): run_graph waits for these subscriptions in the ROS graph and starts the
# sources (`starts_last`: the speech, the bag) only then, so a slow start-up cannot miss their first messages.
format_version: 1

# A run ends when one of its nodes exits (its natural end: exit_when_done, the simulator's duration_s):
# the other nodes get this long to handle its last messages (the recorder, the last horizons), then all
# stop. A node exiting with an error stops the graph at once.
shutdown_delay_s: 1.0

nodes:
  prosody_audio:
    package: prosody_audio
    executable: prosody_node
    params_file: config/prosody_audio.yaml
    starts_last: true
    remappings:
      syllables: /speech/syllables
      voice_activity: /speech/voice_activity
      emphasis: /speech/emphasis
  gesture_model:
    package: gesture_model
    executable: gesture_model_node
    params_file: config/gesture_model.yaml
    inputs: [syllables]
    remappings:
      syllables: /speech/syllables
      voice_activity: /speech/voice_activity
      horizon: /gesture/horizon
  motion_planner:
    package: motion_planner
    executable: motion_planner_node
    params_file: config/motion_planner.yaml
    inputs: [horizon]
    remappings:
      horizon: /gesture/horizon
      emphasis: /speech/emphasis
      joint_trajectory: /joint_trajectory
  simulator:
    package: gesture_sim
    executable: simulator_node
    params_file: config/simulator.yaml
    inputs: [joint_trajectory]
    remappings:
      joint_trajectory: /joint_trajectory
      joint_states: /joint_states
  bag_recorder:
    package: gesture_bag
    executable: bag_recorder
    params_file: config/bag_recorder.yaml
    # what model, planner and simulator publish from their start, before the speech (the recorder
    # subscribes to a topic once it has a publisher)
    inputs: [/gesture/horizon, /joint_trajectory, /joint_states]
    inputs_if_published: true
  bag_player:
    package: gesture_bag
    executable: bag_player
    params_file: config/bag_player.yaml
    starts_last: true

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
  audio_path:
    default: ""
    type: str
    description: WAV the simulator muxes into the MP4 (needs video_path).
    sets: {simulator: audio_path}
  audio_source:
    default: "file"
    type: str
    description: Where the prosody node hears speech - file, mic or topic.
    sets: {prosody_audio: source}
  audio_file:
    default: ""
    type: str
    description: WAV/FLAC the prosody node reads (audio_source file), paced in real time.
    sets: {prosody_audio: file.path}
  audio_start_delay_s:
    default: "0.0"
    type: float
    description: Node-clock seconds the prosody node waits before the first sample of the file.
    sets: {prosody_audio: file.start_delay_s}
  audio_wait_for_subscribers:
    default: "0"
    type: int
    description: The prosody node starts the file once this many subscribers are on the syllables topic.
    sets: {prosody_audio: file.wait_for_subscribers}
  exit_when_done:
    default: "true"
    type: bool
    description: The prosody node exits after the file's last syllable, the bag player after its last message, which ends the run (false keeps them, and so the graph, up).
    sets: {prosody_audio: exit_when_done, bag_player: exit_when_done}
  model_path:
    default: ""
    type: str
    description: Gesture model file (.npz); empty for the default model (gesture_model.default_model). The planner compares its parameter distribution with the library's.
    sets: {gesture_model: model_path, motion_planner: model_path}
  library_path:
    default: ""
    type: str
    description: Motion library file (.npz) of the planner; empty for the default library (motion_planner.default_library).
    sets: {motion_planner: library_path}
  horizon_scale_matching:
    default: "off"
    type: str
    description: "\"quantile\" maps the model's horizons onto the library's parameter scale (needs model_path); \"off\" passes them as they come."
    sets: {motion_planner: horizon_scale_matching}
  bag_output:
    default: ""
    type: str
    description: Bag directory the recorder writes (MCAP); empty for rosbag2_<date> in the working directory.
    sets: {bag_recorder: output}
  record_all_topics:
    default: "false"
    type: bool
    description: The recorder records every topic (e.g. the planner's ~/timing), not only the pipeline's.
    sets: {bag_recorder: all_topics}
  planner_timing:
    default: "false"
    type: bool
    description: The planner publishes ~/timing (callback start, duration, horizon latency) for the benchmarks.
    sets: {motion_planner: publish_timing}
  bag:
    default: ""
    type: str
    description: Bag the player replays (replay graph).
    sets: {bag_player: bag}
  replay_topics:
    default: "/speech/syllables"
    type: str_list
    description: Comma-separated topics the bag player replays; by default only the replay graph's input (the syllables; with publish_clock also a new /clock), so the recorded horizons, trajectories and joint states are not published again beside the live nodes' output. Empty replays every recorded topic.
    sets: {bag_player: topics}
  replay_rate:
    default: "1.0"
    type: float
    description: Replay speed of the bag player (1 = recorded timing, 0 = as fast as possible).
    sets: {bag_player: rate}
  publish_clock:
    default: "false"
    type: bool
    description: The bag player publishes /clock with the bag's time (with use_sim_time:=true).
    sets: {bag_player: publish_clock}
  replay_wait_for_subscribers:
    default: "2"
    type: int
    description: The bag player starts once every replayed topic has this many subscribers (at most its wait_timeout_s, then it warns and starts); 2 = the replay graph's model and recorder, so a fast replay's first messages are not lost to the recorder's discovery.
    sets: {bag_player: wait_for_subscribers}

graphs:
  # Nodes are added to a graph once their executable exists (see the README's status table).
  sim: [simulator]
  pipeline: [prosody_audio, gesture_model, motion_planner, simulator]
  # the pipeline and a recorder of every pipeline topic (scripts/demo.sh)
  demo: [prosody_audio, gesture_model, motion_planner, simulator, bag_recorder]
  # a recorded bag's syllables through model, planner and simulator, recorded again (demo.sh --bag)
  replay: [bag_player, gesture_model, motion_planner, simulator, bag_recorder]
