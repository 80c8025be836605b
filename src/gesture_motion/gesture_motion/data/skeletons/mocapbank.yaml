# mocapbank skeleton (as in the bvhtoolbox test data): 19 joints, root Hips with 6 channels,
# other joints 3 rotation channels Z X Y, centimetres. Here "LeftShoulder" is the upper-arm joint and
# "LeftCollar" the clavicle, so the report's shoulder is LeftShoulder measured against Chest2 (clavicle
# included); the abdomen is Chest2 against Hips (Chest and Chest2 together).
name: mocapbank
description: mocapbank skeleton (Hips, Chest, Chest2, LeftCollar, LeftShoulder, LeftElbow, LeftWrist, ...)
units: cm
scale_to_metres: 0.01
joints:
  pelvis:         {bvh: Hips, weight: 1.0}
  abdomen:        {bvh: Chest2, relative_to: Hips, weight: 1.0}
  neck:           {bvh: Neck, weight: 0.5}
  left_shoulder:  {bvh: LeftShoulder, relative_to: Chest2, weight: 0.6}
  left_elbow:     {bvh: LeftElbow, weight: 0.4}
  left_wrist:     {bvh: LeftWrist, weight: 0.1}
  right_shoulder: {bvh: RightShoulder, relative_to: Chest2, weight: 0.6}
  right_elbow:    {bvh: RightElbow, weight: 0.4}
  right_wrist:    {bvh: RightWrist, weight: 0.1}
  left_hip:       {bvh: LeftHip, weight: 0.6}
  left_knee:      {bvh: LeftKnee, weight: 0.3}
  left_foot:      {bvh: LeftAnkle, weight: 0.1}
  right_hip:      {bvh: RightHip, weight: 0.6}
  right_knee:     {bvh: RightKnee, weight: 0.3}
  right_foot:     {bvh: RightAnkle, weight: 0.1}
points:
  left_hand: LeftWrist
  right_hand: RightWrist
  head: Head
