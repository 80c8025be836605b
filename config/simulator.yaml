# Parameters of the gesture_sim `simulator` node (gesture_sim/simulator_node.py, PARAMETERS).
# Use: simulator_node --ros-args --params-file config/simulator.yaml
simulator:
  ros__parameters:
    urdf_path: ""            # empty: $GESTURE_ROOT/urdf/gesture_humanoid.urdf, else the checkout's urdf/
    limits_path: ""          # acceleration-limit YAML; empty: urdf/gesture_humanoid_limits.yaml
    control_rate_hz: 100.0   # servo reference updates per second of sim time
    publish_rate_hz: 100.0   # /joint_states per second of sim time (<= control_rate_hz)
    headless_fast: false     # true: step as fast as possible, publish /clock, stamp in sim time
    realtime_factor: 1.0     # sim seconds per node-clock second (real-time mode only)
    limit_policy: "clamp"    # trajectory positions/velocities outside the limits: "clamp" or "reject"
    video_path: ""           # MP4 file to write (sim-time frames); empty: no video
    audio_path: ""           # WAV muxed into the MP4 as AAC (needs video_path); the video ends with the
                             # shorter of the two streams, the simulation itself goes on
    video_fps: 30.0
    width: 320               # render size (even numbers for H.264)
    height: 240
    duration_s: 0.0          # stop after this much sim time and finalise the MP4; 0: run until shut down
    snapshot_dir: "output/snapshots"   # ~/snapshot (std_srvs/Trigger) writes PNGs here
