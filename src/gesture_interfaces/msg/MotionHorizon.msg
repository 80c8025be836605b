# Predicted motion parameters for the next steps (Levine 2009, sections 5.5 and 7.1).
# header.stamp: when the prediction was made.
std_msgs/Header header

# ROS time at which step 0 of the horizon begins; step k covers
# [first_step_stamp + k * step_period, first_step_stamp + (k + 1) * step_period).
builtin_interfaces/Time first_step_stamp
builtin_interfaces/Duration step_period

# One entry per step: predicted mean, and per-step standard deviation of each parameter.
MotionParameters[] mean
MotionParameters[] stddev

# Which model and which inference mode produced it ("viterbi", "alpha", "gamma", "alpha_gamma").
string model_name
string inference_mode

# Which reading of the report's section-3.3 parameters the values follow: "magnitude" (mean of the
# per-frame magnitudes, the project default) or "printed" (the formulas as printed); see
# gesture_model/motion_parameters.py. A planner whose motion library was built with the other reading
# rejects the horizon (the numbers would mean something else). Empty: not stated (accepted).
string parameter_reading

# seq of the newest syllable the prediction has seen; true when produced in silence decay.
uint32 last_syllable_seq
bool in_silence
