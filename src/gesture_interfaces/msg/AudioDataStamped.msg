# Field-compatible with audio_common_msgs/AudioDataStamped.
# header.stamp: capture time of the first sample in the buffer.
std_msgs/Header header
AudioData audio
