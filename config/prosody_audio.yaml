# Parameters of the prosody_audio node (src/prosody_audio/prosody_audio/prosody_node.py).
# Start: prosody_node --ros-args --params-file config/prosody_audio.yaml -p file.path:=speech.wav
# Every value is checked at start; a bad one stops the node with a message naming the parameter (exit 2).
prosody_audio:
  ros__parameters:
    # Audio input: "file" (WAV/FLAC), "mic" (sounddevice/PortAudio) or "topic" (raw PCM messages).
    source: file
    # Voice/speaker id: header.frame_id of every message, and <id> of the ros4hri topic names.
    voice_id: voice_0
    # "plain": the *_topic names below (relative, remappable);
    # "ros4hri": /humans/voices/<voice_id>/{syllables,pitch,intensity,is_speaking,emphasis}.
    topic_style: plain
    syllables_topic: syllables          # gesture_interfaces/SyllableProsody, reliable, depth 100
    pitch_topic: pitch                  # std_msgs/Float32 per 10 ms frame, Hz, NaN when unvoiced
    intensity_topic: intensity          # std_msgs/Float32 per 10 ms frame, dB
    voice_activity_topic: voice_activity  # std_msgs/Bool on every change, latched (transient local)
    publish_frames: false               # per-frame pitch and intensity (100 messages/s each)
    publish_voice_activity: true
    emphasis_topic: emphasis            # std_msgs/Header at each onset of a loud syllable (stamp: its frame)
    publish_emphasis: true
    calibration_syllables: 20           # speaker normalisation: syllables before normalization_calibrated
    vad_hangover_s: 0.1                 # voice activity stays on this long after the last voiced frame
                                        # (the model node's silence: short, so the character rests in pauses)
    exit_when_done: false               # file source: exit after the last syllable (else stay idle)

    file:
      path: ""                          # required when source is "file"
      realtime: true                    # true: paced by the node clock (sim time too); false: as fast as possible
      loop: false                       # repeat the file forever (audio time keeps increasing)
      start_delay_s: 0.0                # wait this long (node clock) before the first sample
      wait_for_subscribers: 0           # and until this many subscribers are on the syllables topic
      chunk_ms: 10.0                    # chunk pushed into the analysis

    mic:
      device: ""                        # "" = default input; a name (or unique part of it) or an index
      sample_rate: 16000                # 8000..48000 Hz
      block_ms: 10.0                    # PortAudio block; overruns are filled with silence and logged
      channels: 1                       # captured channels, mixed down to mono

    topic:
      audio_topic: audio
      audio_msg_type: AudioStamped      # "AudioStamped" (format inside) or "AudioDataStamped" (+ AudioInfo)
      audio_info_topic: audio_info      # gesture_interfaces/AudioInfo, only for AudioDataStamped
      depth: 100                        # subscription depth
      reliability: reliable             # "reliable" or "best_effort" (needed for sensor-data publishers)

    # Analysis settings: the fields of prosody_audio.config.ProsodyConfig (Praat defaults; see there).
    prosody:
      pitch_floor_hz: 75.0
      pitch_ceiling_hz: 600.0
