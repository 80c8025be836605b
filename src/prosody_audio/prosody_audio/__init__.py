"""Speech prosody for gesture: pitch, intensity and syllables (Levine 2009, chapter 4), and the prosody node."""
