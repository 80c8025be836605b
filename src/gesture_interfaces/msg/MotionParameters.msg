# The five motion parameters of Levine (2009), section 3.3, computed from the hand positions
# over one gesture-phase segment (or averaged over a time step when on the common grid).
# Log values are natural logarithms of SI quantities (m, m/s, m/s^2, m^2/s^3).

# T: temporal extent t_n - t_1, seconds.
float32 temporal_extent_s
# D: log of the maximum displacement of the hands from the segment's first pose.
float32 log_displacement
# V: log of the mean velocity norm.
float32 log_velocity
# A: log of the mean acceleration norm.
float32 log_acceleration
# C: log of the mean curvature norm |v x a|.
float32 log_curvature
