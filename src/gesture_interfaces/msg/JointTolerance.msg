# Tolerance on one joint while following a trajectory. Field-compatible with
# control_msgs/JointTolerance (control_msgs has no wheel). 0 = unspecified (server default),
# -1 = no tolerance on this quantity.
string name
float64 position
float64 velocity
float64 acceleration
