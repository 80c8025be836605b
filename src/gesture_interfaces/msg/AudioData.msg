# Raw audio bytes. Field-compatible with audio_common_msgs/AudioData (which is not available
# as a wheel), so a bridge or a bag written with that type maps one-to-one.
uint8[] data
