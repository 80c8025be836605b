"""What the models read and write (Levine 2009, chapter 4 and section 3.3).

Inputs ``x`` are the prosody features per grid step, outputs ``y`` the motion parameters of the
segment that covers the step. A module of its own so that inference and the models share the
names without importing each other.
"""

INPUT_FEATURES: tuple[str, ...] = ("F0", "dF0_dt", "intensity")
OUTPUT_FEATURES: tuple[str, ...] = ("T", "V", "D", "A", "C")
N_INPUT = len(INPUT_FEATURES)
N_OUTPUT = len(OUTPUT_FEATURES)
