# Parameters of the motion_planner node (src/motion_planner/motion_planner/planner_node.py, PARAMETERS).
# Start: motion_planner_node --ros-args --params-file config/motion_planner.yaml
# Topics: subscribes "horizon" (MotionHorizon), "estop" (std_msgs/Bool, any QoS), "deadman" (std_msgs/Bool,
# when deadman_timeout_s > 0), "joint_states" (start pose, then the closed loop); publishes "joint_trajectory" (JointTrajectory, reliable) or sends goals to the
# action "follow_joint_trajectory". graph.yaml remaps horizon -> /gesture/horizon, joint_trajectory -> /joint_trajectory.
# Every value is checked at start; a bad one stops the node with a message naming it (exit status 2).
motion_planner:
  ros__parameters:
    # --- motion library (report sections 7.2-7.3) ---
    # .npz written by motion_planner.segment_library.SegmentLibrary.save. Empty: library_bvh_dir, else the
    # SYNTHETIC default library (motion_planner.default_library: 4 min of the character's gesture vocabulary,
    # gesture_motion.character_gestures, seed 0, built in about 10 s on first start and cached in
    # $GESTURE_ROOT/.cache/motion_planner).
    library_path: ""
    # Build the library at start from every *.bvh in this folder (another person's or an artist's motion,
    # section 8.1), with this skeleton map (name such as genea2023 / gesture_humanoid, or a YAML; empty: detect).
    # With joint_map "character" the motion is retargeted onto the character first (motion_planner.corpus_library;
    # python -m motion_planner.corpus_library DIR -o lib.npz builds the same library once, for library_path).
    library_bvh_dir: ""
    library_skeleton: ""
    # --- model and library on one scale (motion_planner.scale_matching) ---
    # The gesture model file (the model node's): at start its stored parameter distribution (gesture-train
    # writes it) is compared with the library's, with a warning per parameter that does not overlap.
    # Empty: no check. graph.yaml's model_path launch argument sets it for both nodes.
    model_path: ""
    # "quantile": every horizon's means are mapped from the model's distribution onto the library's by their
    # quantile (and its standard deviations by the map's slope) before selection; "off": horizons as they come.
    horizon_scale_matching: "off"
    # --- target robot ---
    # Joint map: "character" (the MuJoCo humanoid), "arm6" (generic 6-DoF arm) or a joint-map YAML path.
    joint_map: "character"
    # URDF (and acceleration-limit YAML) whose limits every streamed point must respect.
    # Empty: the joint map's own limits (character: urdf/gesture_humanoid.urdf + _limits.yaml).
    urdf_path: ""
    limits_path: ""
    # Safety margins: the planner uses velocity/acceleration limits x these factors, in (0, 1];
    # the check before sending always uses the full URDF limits. 0.8 on the acceleration: a position servo
    # overshoots a setpoint's acceleration switch by up to ~1.45x (bench/bench_fault_matrix.py measures the
    # executed motion), so planned at 0.8x the executed acceleration stays within the URDF limit's 1.5x. 0.9 on
    # the velocity: the servo's overshoot of a fast approach took the GENEA library's strokes to 1.08x the
    # velocity limit when planned at the full limit (executed /joint_states of its demo on the utterance).
    velocity_scale: 0.9
    acceleration_scale: 0.8
    # --- output ---
    # "topic": JointTrajectory on joint_trajectory (the simulator, or remap to a joint_trajectory_controller's
    # /<controller>/joint_trajectory). "action": a FollowJointTrajectory goal per period to follow_joint_trajectory,
    # each replacing the previous one (gesture_interfaces copy of control_msgs' action, same fields).
    output_mode: "topic"
    # Messages per second (>= 50); each carries the points from now to lookahead_s ahead, 1/stream_rate_hz apart.
    # With use_sim_time (a replay's /clock, possibly R x real time): one point per 1/stream_rate_hz s of SIM time;
    # a steady-clock tick every 1/stream_rate_hz s of wall time sends the points not sent yet up to
    # lookahead_s x R of sim time ahead (lookahead_s stays a wall-clock margin). With these values a 20x replay
    # keeps up on 2 cores when they are not loaded by other jobs (bench/bench_replay_throughput.py, README).
    stream_rate_hz: 100.0
    lookahead_s: 0.1
    # --- safety ---
    # No valid horizon for this long (after the first one): decelerate within the acceleration limits and hold.
    watchdog_timeout_s: 0.5
    # Held this long without a horizon: ramp to the rest pose, every joint at most rest_speed_rad_s
    # (per joint, in joint space; acceleration within the URDF limits).
    watchdog_hold_s: 2.0
    rest_speed_rad_s: 0.3
    # Wait this long for joint_states (the robot's current pose) before starting from the rest pose.
    initial_state_timeout_s: 1.0
    # E-stop ("estop", std_msgs/Bool from any publisher QoS: true stops at the acceleration limit and holds,
    # only an explicit false releases; motion resumes with the next horizon). At start the planner holds still
    # until it has heard the e-stop state, at most start_held_s (a latched publisher answers at discovery),
    # or start_held_max_s while an e-stop publisher is in the graph but not heard yet (a busy machine);
    # require_estop_release: true holds until an explicit false (a real arm). estop_state_path: a file that
    # keeps a latched e-stop across planner restarts (JSON {"estop": true}); empty: not kept.
    start_held_s: 1.0
    start_held_max_s: 10.0
    require_estop_release: false
    estop_state_path: ""
    # Deadman: > 0 enables it; a true std_msgs/Bool on "deadman" must arrive at least this often (s), else the
    # arm brakes at the acceleration limit and holds; heartbeats back + a fresh horizon resume the motion.
    deadman_timeout_s: 0.0
    # Closed loop: when the measured arm (joint_states) is further than replan_tolerance_rad from the motion it
    # was commanded at any time in the last replan_lag_s (a servo lags its setpoint), re-plan from the
    # measured position and velocity (a late or rejected message, a lagging controller, a pause). 0: off.
    replan_tolerance_rad: 0.1
    replan_lag_s: 0.1
    # Closed loop, real time: joint_states silent for joint_states_timeout_s mean the receiver may not be running
    # the messages either (a starved executor: a joint_trajectory_controller's control loop goes on with the last
    # message it accepted -- its plan, lookahead_s long, then its braking tail). The planner then plans no new
    # motion: the plan runs to the end of that message's and brakes as its tail does, then holds, so the message
    # the receiver accepts when it runs again commands where the arm is (a stock controller samples a late message
    # where it is by then, with no limit). Fresh joint_states end the hold: the motion goes on from the hold's plan
    # when the arm is on it, else restarts from the measured position and velocity.
    # 0: half of lookahead_s; at most lookahead_s minus one stream period (checked). A hold that was not needed
    # (joint_states in a burst) only brakes the arm for a moment. Not under use_sim_time.
    joint_states_timeout_s: 0.0
    # Horizons whose last step ended more than max_age_s ago, or whose first step is more than max_lead_s
    # ahead, are dropped (stamps on another clock).
    horizon_max_age_s: 2.0
    horizon_max_lead_s: 2.0
    # --- selection (section 7.2) and idle behaviour ---
    # Before the first horizon (and when it has run out): "low_energy" calm segments, or "rest" (rest pose).
    idle_mode: "low_energy"
    smoothness_weight: 1.0
    parameter_weight: 1.0
    # Section 8.1's stochastic selection among the best candidates, seeded.
    stochastic: false
    seed: 0
    # --- speech behaviour (motion_planner/planner.py module docstring; README "Behaviour on real speech") ---
    # Silence is rest: a horizon with in_silence cuts the playing segment; the pose is held silence_hold_s (a
    # short pause is a held pose), then settles to the rest pose on a minimum-jerk path in silence_settle_s,
    # all joints together, none faster than silence_rest_speed_rad_s (nor beyond the URDF limits: the limits
    # filter shapes every point). The next speech horizon starts a segment at once.
    silence_hold_s: 0.8
    silence_settle_s: 0.6
    silence_rest_speed_rad_s: 3.0
    # Emphasis is a beat: a horizon whose predicted log velocity rises by emphasis_threshold library standard
    # deviations over the previous one cuts the segment selection_lead_s later and asks the next selection
    # for a stroke (its arm joints' speed peak near the cut, weighted by stroke_weight). 0: strokes only at
    # segment ends, as in the report.
    emphasis_threshold: 0.5
    stroke_weight: 1.0
    # An emphasis onset (the prosody node's `emphasis`, a loud syllable rising) cuts the playing segment at
    # once, re-planning the look-ahead already sent, and enters the next one stroke_rise_s before its stroke
    # (its arm joints' speed peak, the faster strokes preferred, at least stroke_after_s of the segment
    # after the stroke: its hold or retraction); segments starting within stroke_hold_s after that stroke
    # pay stroke_weight for a faster stroke than it. stroke_calm_floor < 1: the next onset's beat within
    # stroke_hold_s is no faster than the last, down to that rank of the library's strokes (0.5: the median;
    # better stroke timing with the default and trained libraries, but with the GENEA library the
    # utterance's envelope-speed correlation fell to 0.06, so 1: off).
    stroke_rise_s: 0.05
    stroke_hold_s: 0.8
    stroke_after_s: 0.3
    stroke_calm_floor: 1.0
    # No immediate repeats: the last recent_window segments played are excluded while other candidates
    # remain, near-copies of them pay up to recent_weight more. 0: the report's selector.
    recent_window: 8
    recent_weight: 1.0
    # Lockstep replay (gesture-bag-lockstep sets it, with use_sim_time): tick every lookahead_s of ROS time,
    # horizons applied at the next tick, the start-up wait in ROS time: the output depends on the bag alone.
    lockstep: false
    # --- diagnostics ---
    # At most one warning per kind (per horizon field, limits, action) per this many seconds.
    warn_interval_s: 5.0
    # Publish ~/timing (callback start, duration, horizon latency) for bench/bench_planner_node.py.
    publish_timing: false
