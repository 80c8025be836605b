"""The MuJoCo self-collision check: a hand in the belly collides, the rest pose and gesture poses do not."""

from __future__ import annotations

import numpy as np
import pytest

from gesture_motion.character import load_rest_pose
from gesture_motion.self_collision import SelfCollisionChecker


@pytest.fixture(scope="module")
def checker() -> SelfCollisionChecker:
    return SelfCollisionChecker()


def test_rest_pose_is_clear(checker: SelfCollisionChecker) -> None:
    rest = checker.pose_vector(load_rest_pose())
    assert not checker.collides(rest)
    assert checker.closest(rest).distance_m > checker.clearance_m


def test_right_hand_in_the_belly_collides_with_the_torso(checker: SelfCollisionChecker) -> None:
    # the forearm turned inward across the belly (the pose the issue reported)
    belly = dict(load_rest_pose(), right_shoulder_x=1.3, right_shoulder_y=0.8, right_shoulder_z=0.35, right_elbow=1.8)
    pose = checker.pose_vector(belly)
    assert checker.collides(pose)
    contact = checker.closest(pose)
    assert contact.limb_link.startswith("right_") and contact.body_link in ("torso", "pelvis")
    assert contact.distance_m < 0


def test_hands_through_each_other_collide(checker: SelfCollisionChecker) -> None:
    # both forearms turned inward in front of the chest until the hands cross
    crossed = dict(load_rest_pose(), left_shoulder_x=-1.2, left_shoulder_y=1.0, left_shoulder_z=-0.9, left_elbow=1.2,
                   right_shoulder_x=1.2, right_shoulder_y=1.0, right_shoulder_z=0.9, right_elbow=1.2)
    contact = checker.closest(checker.pose_vector(crossed))
    assert contact.distance_m < checker.clearance_m


def test_colliding_frames_marks_only_the_colliding_ones(checker: SelfCollisionChecker) -> None:
    rest = checker.pose_vector(load_rest_pose())
    belly = checker.pose_vector(dict(load_rest_pose(), right_shoulder_x=1.3, right_shoulder_y=0.8,
                                     right_shoulder_z=0.35, right_elbow=1.8))
    np.testing.assert_array_equal(checker.colliding_frames(np.stack([rest, belly, rest])), [False, True, False])


def test_unknown_joint_is_named(checker: SelfCollisionChecker) -> None:
    with pytest.raises(KeyError, match="left_knee"):
        checker.pose_vector({"left_knee": 0.3})
