# The project's humanoid (urdf/gesture_humanoid.urdf, see urdf/README.md): zero pose = T-pose = BVH rest
# pose, every joint frame aligned with the world (REP 103: x forward, y left, z up). BVH axes (x left,
# y up, z forward) map by the cyclic renaming BVH z -> x, x -> y, y -> z, so each 3-DoF joint's rotation,
# conjugated into robot axes, splits exactly into its hinge chain <joint>_x -> _y -> _z (intrinsic XYZ).
# Elbows are single hinges (left axis -z, right +z): the twist about that axis is taken. The character's
# pelvis is fixed, so the report pelvis (and the legs) drive nothing.
name: character
description: gesture_humanoid upper body (abdomen, neck, shoulders, elbows, wrists)
axes: {x: y, y: z, z: x}
limits: character
rest_pose: character
joints:
  abdomen_x: {source: abdomen, euler: XYZ, index: 0}
  abdomen_y: {source: abdomen, euler: XYZ, index: 1}
  abdomen_z: {source: abdomen, euler: XYZ, index: 2}
  neck_x: {source: neck, euler: XYZ, index: 0}
  neck_y: {source: neck, euler: XYZ, index: 1}
  neck_z: {source: neck, euler: XYZ, index: 2}
  left_shoulder_x: {source: left_shoulder, euler: XYZ, index: 0}
  left_shoulder_y: {source: left_shoulder, euler: XYZ, index: 1}
  left_shoulder_z: {source: left_shoulder, euler: XYZ, index: 2}
  left_elbow: {source: left_elbow, axis: [0, 0, -1]}
  left_wrist_x: {source: left_wrist, euler: XYZ, index: 0}
  left_wrist_y: {source: left_wrist, euler: XYZ, index: 1}
  left_wrist_z: {source: left_wrist, euler: XYZ, index: 2}
  right_shoulder_x: {source: right_shoulder, euler: XYZ, index: 0}
  right_shoulder_y: {source: right_shoulder, euler: XYZ, index: 1}
  right_shoulder_z: {source: right_shoulder, euler: XYZ, index: 2}
  right_elbow: {source: right_elbow, axis: [0, 0, 1]}
  right_wrist_x: {source: right_wrist, euler: XYZ, index: 0}
  right_wrist_y: {source: right_wrist, euler: XYZ, index: 1}
  right_wrist_z: {source: right_wrist, euler: XYZ, index: 2}
