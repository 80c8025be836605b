# The project character's own BVH skeleton (gesture_motion.character_skeleton, derived from
# urdf/gesture_humanoid.urdf): BVH joints are named after the URDF joints, one spherical BVH joint
# (Z X Y channels) per x -> y -> z hinge chain, centimetres, root `pelvis` fixed to the world.
# The legs are fixed joints in the URDF (their channels stay 0) but are mapped, so every report
# joint exists. The head has no joint of its own: its frame is the neck's.
name: gesture_humanoid
description: gesture_humanoid character (urdf/gesture_humanoid.urdf) as BVH, joints named after the URDF joints
units: cm
scale_to_metres: 0.01
joints:
  pelvis:         {bvh: pelvis}
  abdomen:        {bvh: abdomen}
  neck:           {bvh: neck}
  left_shoulder:  {bvh: left_shoulder}
  left_elbow:     {bvh: left_elbow}
  left_wrist:     {bvh: left_wrist}
  right_shoulder: {bvh: right_shoulder}
  right_elbow:    {bvh: right_elbow}
  right_wrist:    {bvh: right_wrist}
  left_hip:       {bvh: left_hip}
  left_knee:      {bvh: left_knee}
  left_foot:      {bvh: left_ankle}
  right_hip:      {bvh: right_hip}
  right_knee:     {bvh: right_knee}
  right_foot:     {bvh: right_ankle}
points:
  left_hand: left_wrist     # wrist centre, as the GENEA map: the hand position of section 3.3
  right_hand: right_wrist
  head: neck
