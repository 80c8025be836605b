# Parameters of the gesture_model node (src/gesture_model/gesture_model/model_node.py).
# Start: gesture_model_node --ros-args --params-file config/gesture_model.yaml [-p model_path:=model.npz]
# Topics: subscribes "syllables" (SyllableProsody), publishes "horizon" (MotionHorizon); graph.yaml remaps them.
# Every value is checked at start; a bad one stops the node with a message naming the parameter (exit 2);
# an unusable model file stops it with a message naming the file (exit 1).
gesture_model:
  ros__parameters:
    # Model file (npz from gesture-train). Empty: the default model, see gesture_model.default_model
    # (build it once with: python -m gesture_model.default_model).
    model_path: ""
    # Online state selection of section 5.5: alpha (forward), gamma (direct) or alpha_gamma (hybrid).
    inference_mode: alpha
    # Steps predicted per horizon (9 steps = 3 s at 3 steps/s).
    horizon_steps: 9
    # Grid of the model (section 6.2); must equal the model file's settings.steps_per_second.
    steps_per_second: 3.0
    # A grid step is final this long after its end (unless speech already passed it). Must cover a
    # syllable's length plus the prosody node's publishing delay; syllables arriving later are dropped.
    lateness_s: 0.8
    # No syllable for this long: in_silence, and the horizon assumes the silence continues. The node publishes
    # a horizon as the silence begins, and the planner settles toward the rest pose while it lasts. 0.35 s is
    # longer than most gaps between syllable ends inside a phrase (0.1-0.33 s on jfk.wav; a pause starts at 0.5 s).
    silence_timeout_s: 0.35
    # Follow the prosody node's voice activity (/speech/voice_activity in graph.yaml) once it is heard: the
    # silence begins when the voice stops (vad_hangover_s after the last voiced frame, 0.1 s in
    # config/prosody_audio.yaml) and a horizon is published at every change; a syllable still being spoken is
    # no silence however long it lasts. The syllable timeout alone declared a silence inside every syllable
    # longer than about 0.3 s (a syllable is published when it ends): before 10 of the 28 syllables of jfk.wav
    # and 11 of the 54 of the project's utterance (one demo run each), no pause before any of them.
    voice_activity: true
    # Publish a horizon the moment the silence begins (a one-shot timer), not at the next grid step; the
    # lockstep replay (gesture-bag-lockstep) turns it off, its schedule holds the grid ticks only.
    silence_horizon: true
    # Intensity of silent time, in the model's prosody units (dB for raw features, z for speaker-normalised);
    # .nan: the model file's settings.silence_floor.
    silence_floor: .nan
    # At most one warning per kind of dropped message per this many seconds.
    warn_interval_s: 5.0
