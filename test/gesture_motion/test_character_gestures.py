"""The character's gesture vocabulary: varied, whole-body, within the limits, hands out of the body."""

from __future__ import annotations

from collections import Counter

import numpy as np
import pytest

from gesture_motion.character import default_limits_path, default_urdf_path, load_rest_pose
from gesture_motion.character_gestures import (
    GESTURE_KINDS,
    REST_KINDS,
    CharacterMotion,
    clear_of_body,
    generate_character_motion,
    span_kinds,
)
from gesture_motion.joint_limits import load_joint_limits
from gesture_motion.self_collision import SelfCollisionChecker


@pytest.fixture(scope="module")
def motion() -> CharacterMotion:
    return generate_character_motion(60.0, seed=0, index=0)


def column(motion: CharacterMotion, name: str) -> np.ndarray:
    return motion.angles[:, motion.joint_names.index(name)]


def test_a_minute_has_many_gesture_kinds_and_pauses(motion: CharacterMotion) -> None:
    kinds = Counter(kind for *_, kind in motion.spans)
    assert len(set(kinds) & set(GESTURE_KINDS)) >= 5, kinds
    assert set(kinds) & set(REST_KINDS), kinds
    assert len(motion.strokes) >= 20
    # spans follow each other without overlap
    starts = np.array([s for s, _, _ in motion.spans])
    ends = np.array([e for _, e, _ in motion.spans])
    assert np.all(np.diff(starts) > 0) and np.all(ends[:-1] <= starts[1:] + 1e-9)


def test_torso_and_head_take_part(motion: CharacterMotion) -> None:
    for name, least in (("abdomen_y", 0.12), ("abdomen_z", 0.3), ("neck_y", 0.15), ("neck_z", 0.4), ("neck_x", 0.2)):
        assert np.ptp(column(motion, name)) > least, name


def test_both_hands_and_either_alone_gesture(motion: CharacterMotion) -> None:
    rest = load_rest_pose()
    left = np.abs(column(motion, "left_elbow") - rest["left_elbow"]) > 0.5
    right = np.abs(column(motion, "right_elbow") - rest["right_elbow"]) > 0.5
    assert np.mean(left & right) > 0.05 and np.mean(left & ~right) > 0.02 and np.mean(right & ~left) > 0.02


def test_within_position_and_velocity_limits(motion: CharacterMotion) -> None:
    limits = load_joint_limits(default_urdf_path(), default_limits_path())
    assert motion.joint_names == limits.names
    assert np.all(motion.angles >= limits.lower - 1e-9) and np.all(motion.angles <= limits.upper + 1e-9)
    velocity = np.abs(np.diff(motion.angles, axis=0)) / motion.frame_time
    assert np.all(velocity.max(axis=0) <= limits.velocity)


def test_no_frame_puts_a_hand_into_the_body(motion: CharacterMotion) -> None:
    checker = SelfCollisionChecker()
    order = [motion.joint_names.index(n) for n in checker.joint_names]
    assert not checker.colliding_frames(motion.angles[::3, order]).any()


def test_same_seed_same_motion_other_index_other_motion(motion: CharacterMotion) -> None:
    np.testing.assert_array_equal(generate_character_motion(60.0, seed=0, index=0).angles, motion.angles)
    other = generate_character_motion(60.0, seed=0, index=1)
    assert np.abs(other.angles - motion.angles).mean() > 0.05


def test_a_key_with_the_hand_in_the_belly_is_moved_out() -> None:
    limits = load_joint_limits(default_urdf_path())
    checker = SelfCollisionChecker()
    rest = load_rest_pose()
    belly = dict(rest, right_shoulder_x=1.3, right_shoulder_y=0.8, right_shoulder_z=0.35, right_elbow=1.8)
    pose = np.array([belly.get(n, 0.0) for n in limits.names])
    order = [limits.names.index(n) for n in checker.joint_names]
    assert checker.collides(pose[order])
    cleared, steps = clear_of_body(pose, limits, checker)
    assert steps > 0 and not checker.collides(cleared[order])
    # only the offending (right) arm moved
    moved = [n for n, a, b in zip(limits.names, pose, cleared, strict=True) if abs(a - b) > 1e-9]
    assert moved and all(n.startswith("right_") for n in moved)


def test_span_kinds_takes_the_longest_overlap() -> None:
    spans = ((0.0, 1.0, "rest"), (1.0, 3.0, "beat"), (3.0, 4.0, "listen"))
    assert span_kinds(spans, np.array([0.2, 0.8, 2.9, 5.0]), np.array([0.5, 1.0, 0.9, 1.0])) == [
        "rest", "beat", "listen", "rest"]


def test_bad_duration_is_named() -> None:
    with pytest.raises(ValueError, match="duration_s"):
        generate_character_motion(0.0)
