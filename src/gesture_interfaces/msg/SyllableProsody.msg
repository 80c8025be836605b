# One syllable of speech and its prosody (Levine 2009, sections 4.1 and 4.2).
# Published once per syllable, as soon as its closing boundary is known.
#
# header.stamp: ROS time at which the syllable ended (same clock as start/end/peak);
# header.frame_id: the voice or speaker id (ROS4HRI style, e.g. "voice_0").
std_msgs/Header header

# Running count of syllables from this source, starting at 0; resets only with the node.
uint32 seq

# Syllable boundaries and intensity peak, in ROS time mapped from the audio clock.
builtin_interfaces/Time start
builtin_interfaces/Time end
builtin_interfaces/Time peak

# Raw features averaged over the syllable's voiced frames (x_t = (F0, dF0/dt, I) of section 5.1).
# NaN when the syllable has no voiced frame (mean_f0_hz, mean_df0_dt_hz_per_s only).
float32 mean_f0_hz
float32 mean_df0_dt_hz_per_s
float32 mean_intensity_db
# Fraction of the syllable's pitch frames that were voiced, in [0, 1].
float32 voiced_fraction

# Speaker/channel-normalised features (z-scores against the running speaker statistics).
# normalized_f0 is in semitone units relative to the speaker's mean, divided by its spread.
float32 normalized_f0
float32 normalized_df0_dt
float32 normalized_intensity
# False while the normaliser is still inside its calibration period.
bool normalization_calibrated
