# A generic 6-DoF arm (data/arm6.urdf) driven by the report's RIGHT arm. Zero pose: the arm stretched
# out to the robot's right (-y), like the BVH T-pose, frames aligned with REP 103 (x forward, y left,
# z up); BVH axes map onto them as for the character (BVH z -> x, x -> y, y -> z).
# Chain: shoulder_pitch (z: swing forward) -> shoulder_roll (x: raise/lower) -> shoulder_yaw (y: twist
# about the upper arm) = intrinsic ZXY of the shoulder rotation; elbow about +z (flexes forward);
# wrist_pitch (z) -> wrist_roll (y) = the first two angles of the wrist's intrinsic ZYX decomposition.
name: arm6
description: generic 6-DoF arm (shoulder pitch/roll/yaw, elbow, wrist pitch/roll) following the right arm
axes: {x: y, y: z, z: x}
limits: {urdf: ../arm6.urdf, acceleration: ../arm6_limits.yaml}
rest_pose: {shoulder_pitch: 0.1, shoulder_roll: 1.3, shoulder_yaw: 0.0, elbow: 0.3, wrist_pitch: 0.0, wrist_roll: 0.0}
joints:
  shoulder_pitch: {source: right_shoulder, euler: ZXY, index: 0}
  shoulder_roll: {source: right_shoulder, euler: ZXY, index: 1}
  shoulder_yaw: {source: right_shoulder, euler: ZXY, index: 2}
  elbow: {source: right_elbow, axis: [0, 0, 1]}
  wrist_pitch: {source: right_wrist, euler: ZYX, index: 0}
  wrist_roll: {source: right_wrist, euler: ZYX, index: 1}
