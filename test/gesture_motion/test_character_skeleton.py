"""The character's BVH skeleton (gesture_motion.character_skeleton) against its URDF."""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from gesture_motion.bvh import format_bvh, parse_bvh
from gesture_motion.character_skeleton import (
    CharacterSkeletonError,
    bvh_to_urdf,
    degrees_within_limits,
    load_character_skeleton,
)
from gesture_motion.kinematics import forward_kinematics
from gesture_motion.segmentation import motion_energy_of
from gesture_motion.skeleton import detect_skeleton_map, load_skeleton_map

# BVH joint -> URDF link whose frame origin is that joint
LINK_OF_JOINT = {
    "pelvis": "pelvis", "abdomen": "torso", "neck": "head",
    "left_shoulder": "left_upper_arm", "left_elbow": "left_forearm", "left_wrist": "left_hand",
    "right_shoulder": "right_upper_arm", "right_elbow": "right_forearm", "right_wrist": "right_hand",
    "left_hip": "left_thigh", "left_knee": "left_shank", "left_ankle": "left_foot",
    "right_hip": "right_thigh", "right_knee": "right_shank", "right_ankle": "right_foot",
}


def urdf_link_positions(urdf_path: Path, angles: dict[str, float]) -> dict[str, np.ndarray]:
    """World position of every link frame by an independent chain walk over urdf_parser_py's model."""
    logging.getLogger("urdf_parser_py").setLevel(logging.ERROR)
    from urdf_parser_py.urdf import URDF

    robot = URDF.from_xml_file(str(urdf_path))
    by_child = {j.child: j for j in robot.joints}
    cache: dict[str, tuple[np.ndarray, np.ndarray]] = {robot.get_root(): (np.eye(3), np.zeros(3))}

    def frame(link: str) -> tuple[np.ndarray, np.ndarray]:
        if link not in cache:
            joint = by_child[link]
            parent_r, parent_p = frame(joint.parent)
            xyz = np.array(joint.origin.xyz) if joint.origin is not None else np.zeros(3)
            rpy = joint.origin.rpy if joint.origin is not None else [0, 0, 0]
            origin_r = Rotation.from_euler("xyz", rpy).as_matrix()
            r = parent_r @ origin_r
            if joint.type == "revolute":
                r = r @ Rotation.from_rotvec(np.array(joint.axis) * angles.get(joint.name, 0.0)).as_matrix()
            cache[link] = (r, parent_p + parent_r @ xyz)
        return cache[link]

    return {link.name: frame(link.name)[1] for link in robot.links}


@pytest.fixture(scope="module")
def skeleton():
    return load_character_skeleton()


def bvh_positions_in_urdf_frame(skeleton, q: np.ndarray) -> dict[str, np.ndarray]:
    motion = parse_bvh(format_bvh(skeleton.motion(q[None, :], 1 / 30), precision=8))  # through the file format
    pose = forward_kinematics(motion, scale=0.01)
    return {name: bvh_to_urdf(pose.world_positions[0, j]) for j, name in enumerate(motion.joint_names)}


def test_rest_pose_fk_matches_urdf_link_positions(skeleton) -> None:
    urdf = urdf_link_positions(Path(skeleton.source), {})
    bvh = bvh_positions_in_urdf_frame(skeleton, np.zeros(len(skeleton.hinge_names)))
    for joint, link in LINK_OF_JOINT.items():
        np.testing.assert_allclose(bvh[joint], urdf[link], atol=1e-9, err_msg=joint)
    # T-pose: left hand at shoulder height, 0.19 + 0.29 + 0.26 m to the left of the body axis
    np.testing.assert_allclose(bvh["left_wrist"], [0.0, 0.74, 0.95 + 0.10 + 0.37], atol=1e-9)


def test_posed_fk_matches_urdf_for_random_hinge_angles(skeleton) -> None:
    rng = np.random.default_rng(3)
    lower, upper = skeleton.lower_upper()
    for _ in range(5):
        q = rng.uniform(lower, upper)
        urdf = urdf_link_positions(Path(skeleton.source), dict(zip(skeleton.hinge_names, q, strict=True)))
        bvh = bvh_positions_in_urdf_frame(skeleton, q)
        for joint, link in LINK_OF_JOINT.items():
            np.testing.assert_allclose(bvh[joint], urdf[link], atol=1e-6, err_msg=joint)


def test_hinge_angles_round_trip_and_limits(skeleton) -> None:
    rng = np.random.default_rng(1)
    q = skeleton.clip_to_limits(rng.normal(0, 1.5, (10, len(skeleton.hinge_names))))
    motion = skeleton.motion(q, 1 / 30)
    np.testing.assert_allclose(skeleton.hinge_angles(motion), q, atol=1e-12)
    assert degrees_within_limits(skeleton, motion)
    lower, _ = skeleton.lower_upper()
    assert not degrees_within_limits(skeleton, skeleton.motion(np.tile(lower - 0.1, (2, 1)), 1 / 30))


def test_skeleton_map_fits_and_segmentation_runs(skeleton) -> None:
    t = np.arange(90) / 30
    q = skeleton.angles_array({"left_elbow": 0.5 + 0.4 * np.sin(2 * np.pi * t)}, len(t))
    motion = skeleton.motion(q, 1 / 30)
    assert detect_skeleton_map(motion).name == "gesture_humanoid"
    resolved = load_skeleton_map("gesture_humanoid").resolve(motion)
    assert resolved.missing_optional == ()
    z = motion_energy_of(motion, resolved)
    # z = u_elbow * omega^2 = 0.4 (0.4 * 2 pi cos 2 pi t)^2; the backward difference at frame 5 is the speed
    # half a frame earlier
    t_mid = 4.5 / 30
    assert z[5] == pytest.approx(0.4 * (0.4 * 2 * np.pi * np.cos(2 * np.pi * t_mid)) ** 2, rel=0.01)


def test_bad_urdf_names_file_and_joint(tmp_path, skeleton) -> None:
    text = Path(skeleton.source).read_text().replace('<origin xyz="0 0.19 0.37" rpy="0 0 0"/>',
                                                     '<origin xyz="0 0.19 0.37" rpy="0 0.1 0"/>', 1)
    bad = tmp_path / "bad.urdf"
    bad.write_text(text)
    with pytest.raises(CharacterSkeletonError, match=r"bad\.urdf: joint 'left_shoulder_x'.*rpy"):
        load_character_skeleton(bad)
