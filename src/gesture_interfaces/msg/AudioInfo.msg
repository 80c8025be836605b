# Audio stream format. Field-compatible with audio_common_msgs/AudioInfo.
# Number of interleaved channels.
uint8 channels
# Samples per second per channel.
uint32 sample_rate
# Sample layout, GStreamer names: S8, U8, S16LE, S24LE, S32LE, F32LE, F64LE.
string sample_format
# Bits per second of the stream (0 if unknown).
uint32 bitrate
# Coding of the data: "raw" (interleaved PCM) is the only one the project decodes.
string coding_format
