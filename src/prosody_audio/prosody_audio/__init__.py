"""Speech prosody for gesture."""
