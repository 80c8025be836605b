# Self-describing audio chunk: format and samples in one message, so a subscriber that joins
# late or a bag replayed alone needs no separate AudioInfo topic.
# header.stamp: capture time of the first sample in the buffer.
std_msgs/Header header
AudioInfo info
AudioData audio
