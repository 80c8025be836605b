"""Retargeting by bone directions: the character's own motion comes back as the same hinge angles."""

from __future__ import annotations

import numpy as np
import pytest

from gesture_motion.character_gestures import generate_character_motion
from gesture_motion.character_skeleton import load_character_skeleton
from gesture_motion.joint_limits import load_joint_limits
from gesture_motion.retarget import retarget_to_character_angles, source_positions
from gesture_motion.skeleton import load_skeleton_map


def test_character_motion_round_trips_through_bone_directions() -> None:
    character = load_character_skeleton()
    motion = generate_character_motion(20.0, seed=4, index=0)
    angles = motion.angles[:, [motion.joint_names.index(n) for n in character.hinge_names]]
    bvh = character.motion(angles, motion.frame_time)
    resolved = load_skeleton_map("gesture_humanoid").resolve(bvh)
    limits = load_joint_limits(character.source)
    bounds = {n: (float(lo), float(hi)) for n, lo, hi in zip(limits.names, limits.lower, limits.upper, strict=True)}
    retargeted = retarget_to_character_angles(*source_positions(bvh, resolved), limits=bounds)
    for joint in ("left_shoulder_x", "left_shoulder_z", "left_elbow", "right_shoulder_x", "right_shoulder_z",
                  "right_elbow", "abdomen_y", "abdomen_z"):
        original = motion.angles[:, motion.joint_names.index(joint)]
        # bone directions fix these exactly (up to the arm's twist when it is straight)
        assert np.median(np.abs(retargeted[joint] - original)) < 0.02, joint
    assert "neck_x" not in retargeted  # the character's head point is its neck: no head direction


def test_missing_joints_are_named() -> None:
    with pytest.raises(ValueError, match="left_hip"):
        retarget_to_character_angles({"pelvis": np.zeros((2, 3))}, None, None)
