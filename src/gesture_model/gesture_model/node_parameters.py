"""The parameters of the ``gesture_model`` node: its table (``gesture_model_node --help`` prints it;
``config/gesture_model.yaml`` gives the reasons)."""

from __future__ import annotations

import math

from gesture_model.inference import ONLINE_MODES
from gesture_ros.parameters import Param, ParameterTable

PARAMETERS = ParameterTable(
    Param("model_path", str, "", "npz model file (gesture-train); empty: the default model, built once with "
          "python -m gesture_model.default_model"),
    Param("inference_mode", str, "alpha", "online state selection of section 5.5: alpha (forward), gamma (direct) "
          "or alpha_gamma (hybrid)", choices=ONLINE_MODES),
    Param("horizon_steps", int, 9, "steps predicted per horizon (9 = 3 s at 3 steps/s)", unit="steps",
          range=(1, 1000), read_only=False),
    Param("steps_per_second", float, 3.0, "the model's grid (section 6.2); must equal its "
          "settings.steps_per_second", unit="1/s", range=(0.1, 100.0)),
    Param("lateness_s", float, 0.8, "a grid step is final this long after its end unless speech already passed "
          "it; syllables arriving later are dropped", unit="s", range=(0.0, 10.0)),
    Param("silence_timeout_s", float, 0.35, "no syllable for this long: in_silence, and the horizon assumes the "
          "silence continues", unit="s", range=(0.01, 60.0), read_only=False),
    Param("voice_activity", bool, True, "follow the prosody node's voice activity (std_msgs/Bool on "
          "'voice_activity') once heard: the silence begins when the voice stops, and a syllable still being "
          "spoken is no silence; false (or none heard): silence_timeout_s alone"),
    Param("silence_horizon", bool, True, "publish a horizon the moment the silence begins (a one-shot timer); "
          "false: at the next grid step (a lockstep replay, whose schedule holds the grid ticks only)"),
    Param("silence_floor", float, math.nan, "intensity of silent time in the model's prosody units (dB raw, z "
          "speaker-normalised); NaN: the model file's settings.silence_floor", allow_nan=True),
    Param("warn_interval_s", float, 5.0, "at most one warning per kind of dropped syllable per interval",
          unit="s", range=(0.0, 3600.0), read_only=False),
)
