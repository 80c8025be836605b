# Acceleration limits (rad/s^2) of arm6.urdf, ros2_control / MoveIt joint_limits.yaml layout.
joint_limits:
  shoulder_pitch: {has_acceleration_limits: true, max_acceleration: 20.0}
  shoulder_roll: {has_acceleration_limits: true, max_acceleration: 20.0}
  shoulder_yaw: {has_acceleration_limits: true, max_acceleration: 25.0}
  elbow: {has_acceleration_limits: true, max_acceleration: 30.0}
  wrist_pitch: {has_acceleration_limits: true, max_acceleration: 40.0}
  wrist_roll: {has_acceleration_limits: true, max_acceleration: 40.0}
