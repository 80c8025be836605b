# GENEA Challenge 2023 skeleton (Talking With Hands capture, exported from MotionBuilder).
# 83 joints, 6 channels each (position channels repeat the offsets), rotation order Z X Y, centimetres.
# Root `body_world` carries the global placement; `b_root` is the pelvis. Twist helper joints
# (b_*_arm_twist, b_*_wrist_twist, b_*_foot_twist) and the scapula joints (p_*_scap) sit between the
# report's joints, so each report joint is measured against the previous report joint (`relative_to`)
# and its angular velocity includes the twist. Weights u_j: see gesture_motion.skeleton.DEFAULT_WEIGHTS.
name: genea2023
description: GENEA 2023 / Talking With Hands skeleton (b_root, b_spine0..3, b_l_arm, b_l_forearm, ...)
units: cm
scale_to_metres: 0.01
joints:
  pelvis:         {bvh: b_root, weight: 1.0}                              # relative to body_world
  abdomen:        {bvh: b_spine3, relative_to: b_root, weight: 1.0}       # whole spine b_spine0..3
  neck:           {bvh: b_neck0, relative_to: b_spine3, weight: 0.5}
  left_shoulder:  {bvh: b_l_arm, relative_to: b_spine3, weight: 0.6}      # includes clavicle + scapula
  left_elbow:     {bvh: b_l_forearm, relative_to: b_l_arm, weight: 0.4}   # includes upper-arm twist
  left_wrist:     {bvh: b_l_wrist, relative_to: b_l_forearm, weight: 0.1} # includes forearm twist
  right_shoulder: {bvh: b_r_arm, relative_to: b_spine3, weight: 0.6}
  right_elbow:    {bvh: b_r_forearm, relative_to: b_r_arm, weight: 0.4}
  right_wrist:    {bvh: b_r_wrist, relative_to: b_r_forearm, weight: 0.1}
  left_hip:       {bvh: b_l_upleg, relative_to: b_root, weight: 0.6}
  left_knee:      {bvh: b_l_leg, relative_to: b_l_upleg, weight: 0.3}
  left_foot:      {bvh: b_l_foot, relative_to: b_l_leg, weight: 0.1}      # includes foot twist
  right_hip:      {bvh: b_r_upleg, relative_to: b_root, weight: 0.6}
  right_knee:     {bvh: b_r_leg, relative_to: b_r_upleg, weight: 0.3}
  right_foot:     {bvh: b_r_foot, relative_to: b_r_leg, weight: 0.1}
points:
  left_hand: b_l_wrist     # wrist centre: the hand position of section 3.3
  right_hand: b_r_wrist
  head: b_head
