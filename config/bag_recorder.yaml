# Parameters of the bag_recorder node (src/gesture_bag/gesture_bag/recorder_node.py).
# Start: bag_recorder --ros-args --params-file config/bag_recorder.yaml -p output:=output/run1
# Stop with Ctrl-C or SIGTERM: the bag is finalised either way and per-topic counts are logged.
# A bad value stops the node with a message naming the parameter (exit 2).
bag_recorder:
  ros__parameters:
    output: ""                 # bag directory; "" = rosbag2_YYYY_MM_DD-HH_MM_SS in the working directory
    overwrite: false           # replace an existing bag directory (never a directory holding other files)
    storage: mcap              # mcap (Foxglove, ros2 bag) or sqlite3
    # The pipeline's topics: /speech/syllables, /speech/voice_activity, /speech/emphasis, /gesture/horizon,
    # /joint_trajectory, /joint_states, /clock, /audio
    pipeline_topics: true
    topics: [""]               # more topics to record ("" entries are ignored)
    all_topics: false          # record every topic that appears in the graph
    exclude_topics: ["/rosout", "/parameter_events"]
    discovery_period_s: 1.0    # graph polling period: a topic is subscribed once it has a publisher
    qos_depth: 1000            # subscription depth (bursts of audio chunks are not dropped)
    use_sim_time: false        # true: receive timestamps from /clock
