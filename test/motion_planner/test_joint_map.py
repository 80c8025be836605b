"""Report-skeleton rotations to the character's hinges and to a 6-DoF arm through YAML joint maps."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from gesture_motion.character import default_limits_path, default_urdf_path
from gesture_motion.joint_limits import load_joint_limits
from motion_planner.joint_map import JointMapError, load_joint_map
from motion_planner.segment_library import REPORT_PARENTS

JOINTS = tuple(REPORT_PARENTS)


def identity_pose() -> np.ndarray:
    return np.tile([0.0, 0.0, 0.0, 1.0], (len(JOINTS), 1))


def test_character_map_drives_every_revolute_joint_of_the_urdf() -> None:
    character = load_joint_map("character")
    urdf_limits = load_joint_limits(default_urdf_path(), default_limits_path())
    assert set(character.joint_names) == set(urdf_limits.names)
    j = character.joint_names.index("left_elbow")
    assert character.limits.upper[j] == urdf_limits.upper[urdf_limits.index("left_elbow")]
    # the BVH rest pose (T-pose) is the character's zero pose
    assert np.allclose(character.to_joint_positions(identity_pose(), JOINTS), 0.0)


def test_bvh_rotations_become_the_matching_hinge_angles() -> None:
    character = load_joint_map("character")
    pose = identity_pose()
    # left forearm swings forward: BVH rotation about y (up) by -90 deg takes +x (left) to +z (forward)
    pose[JOINTS.index("left_elbow")] = Rotation.from_euler("Y", -90, degrees=True).as_quat()
    # abdomen: BVH channels Z X Y = (10, 20, 30) deg map to abdomen_x, _y, _z with the same angles
    pose[JOINTS.index("abdomen")] = Rotation.from_euler("ZXY", [10, 20, 30], degrees=True).as_quat()
    q = dict(zip(character.joint_names, character.to_joint_positions(pose, JOINTS), strict=True))
    assert q["left_elbow"] == pytest.approx(np.pi / 2)  # positive flexes (axis -z on the left)
    assert np.degrees([q["abdomen_x"], q["abdomen_y"], q["abdomen_z"]]) == pytest.approx([10, 20, 30])
    assert q["right_elbow"] == 0.0 and q["neck_x"] == 0.0


def test_joint_angles_round_trip_through_rotations() -> None:
    for name in ("character", "arm6"):
        joint_map = load_joint_map(name)
        rng = np.random.default_rng(0)
        for _ in range(20):
            lo, hi = joint_map.limits.lower, joint_map.limits.upper
            q = rng.uniform(np.maximum(lo, -1.2), np.minimum(hi, 1.2))
            local = joint_map.to_rotations(q, JOINTS, identity_pose())
            assert np.allclose(joint_map.to_joint_positions(local, JOINTS), q, atol=1e-9), name


def test_arm6_follows_the_right_arm_within_its_own_urdf_limits() -> None:
    arm = load_joint_map("arm6")
    assert arm.joint_names == ("shoulder_pitch", "shoulder_roll", "shoulder_yaw", "elbow", "wrist_pitch",
                               "wrist_roll")
    assert np.all(arm.limits.acceleration < np.inf) and np.all(arm.limits.velocity <= 5.0)
    pose = identity_pose()
    # lower the right arm by 70 deg: in BVH it points -x; +70 deg about z (forward) turns it down
    lowered = Rotation.from_euler("Z", 70, degrees=True)
    assert lowered.apply([-1.0, 0, 0])[1] < -0.9
    pose[JOINTS.index("right_shoulder")] = lowered.as_quat()
    q = dict(zip(arm.joint_names, arm.to_joint_positions(pose, JOINTS), strict=True))
    assert q["shoulder_roll"] == pytest.approx(np.radians(70))
    assert np.all(arm.rest_pose >= arm.limits.lower) and np.all(arm.rest_pose <= arm.limits.upper)


def test_bad_joint_maps_name_the_file_and_the_field(tmp_path: Path) -> None:
    cases = {
        "unknown_source.yaml": ("joints:\n  a: {source: tail, euler: XYZ, index: 0}\nname: x\nlimits: character\n",
                                "joints.a.source"),
        "both.yaml": ("name: x\nlimits: character\njoints:\n  left_elbow: {source: left_elbow, euler: XYZ, "
                      "index: 0, axis: [0, 0, 1]}\n", "exactly one"),
        "no_limits.yaml": ("name: x\nlimits: {urdf: nothing.urdf}\njoints:\n  left_elbow: {source: left_elbow, "
                           "axis: [0, 0, 1]}\n", "limits"),
        "bad_axes.yaml": ("name: x\naxes: {x: x, y: x, z: z}\nlimits: character\njoints:\n  left_elbow: "
                          "{source: left_elbow, axis: [0, 0, 1]}\n", "axes"),
        "unknown_joint.yaml": ("name: x\nlimits: character\njoints:\n  tail_x: {source: left_elbow, "
                               "axis: [0, 0, 1]}\n", "tail_x"),
    }
    for filename, (text, expected) in cases.items():
        path = tmp_path / filename
        path.write_text(text)
        with pytest.raises((JointMapError, ValueError), match=expected) as info:
            load_joint_map(path)
        assert filename in str(info.value) or expected in str(info.value)
    with pytest.raises(JointMapError, match="available"):
        load_joint_map("no_such_robot")


def test_numpy_euler_decomposition_matches_scipy() -> None:
    from motion_planner.joint_map import intrinsic_euler

    rotations = Rotation.random(200, random_state=7)
    for sequence in ("XYZ", "ZXY", "ZYX", "YXZ", "XZY", "YZX"):
        assert np.allclose(intrinsic_euler(rotations.as_quat(), sequence), rotations.as_euler(sequence), atol=1e-9)
