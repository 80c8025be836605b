"""Forward kinematics and angular velocities on a hand-computable skeleton, then on the real samples."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from gesture_motion.bvh import BvhMotion, read_bvh
from gesture_motion.kinematics import (
    angular_velocity,
    forward_kinematics,
    hand_positions,
    joint_angular_velocities,
    local_rotations,
    report_angular_velocities,
)
from gesture_motion.skeleton import load_skeleton_map

ZXY6 = ("Xposition", "Yposition", "Zposition", "Zrotation", "Xrotation", "Yrotation")
ZXY3 = ("Zrotation", "Xrotation", "Yrotation")


def chain(frames: list[list[float]], frame_time: float = 0.1) -> BvhMotion:
    """root (6 ch, at origin) -> b at (1, 0, 0) -> c at (0, 1, 0) -> End Site at (0, 0, 2)."""
    return BvhMotion(
        joint_names=["root", "b", "c"],
        parents=np.array([-1, 0, 1]),
        offsets=np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], dtype=float),
        channels=[ZXY6, ZXY3, ZXY3],
        frame_time=frame_time,
        frames=np.array(frames, dtype=float),
        end_site_parents=[2],
        end_site_offsets=np.array([[0, 0, 2]], dtype=float),
    )


#            root: x  y  z  rz rx ry   b: rz rx ry   c: rz rx ry
REST = [0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0]


def frame(**values: float) -> list[float]:
    names = ["x", "y", "z", "root_z", "root_x", "root_y", "b_z", "b_x", "b_y", "c_z", "c_x", "c_y"]
    row = list(REST)
    for key, value in values.items():
        row[names.index(key)] = value
    return row


def test_rest_pose_is_the_sum_of_offsets() -> None:
    pose = forward_kinematics(chain([REST]))
    np.testing.assert_allclose(pose.world_positions[0], [[0, 0, 0], [1, 0, 0], [1, 1, 0]], atol=1e-12)
    np.testing.assert_allclose(pose.end_site_positions[0], [[1, 1, 2]], atol=1e-12)


def test_root_rotation_of_90_degrees_about_z_turns_the_whole_chain() -> None:
    pose = forward_kinematics(chain([frame(root_z=90)]))
    # Rz(90) maps x -> y and y -> -x
    np.testing.assert_allclose(pose.world_positions[0], [[0, 0, 0], [0, 1, 0], [-1, 1, 0]], atol=1e-12)
    np.testing.assert_allclose(pose.end_site_positions[0], [[-1, 1, 2]], atol=1e-12)


def test_child_rotation_only_moves_its_descendants() -> None:
    pose = forward_kinematics(chain([frame(b_z=90)]))
    np.testing.assert_allclose(pose.world_positions[0], [[0, 0, 0], [1, 0, 0], [0, 0, 0]], atol=1e-12)


def test_euler_channels_are_intrinsic_in_listed_order() -> None:
    # channels Z X Y with z = 90, x = 90: R = Rz(90) @ Rx(90); offset (1,0,0) of b stays (0,1,0)
    # after Rz, and c's offset (0,1,0) -> Rx -> (0,0,1) -> Rz -> (0,0,1).
    # Extrinsic composition Rx(90) @ Rz(90) would put c's offset at (-1,0,0) instead.
    pose = forward_kinematics(chain([frame(root_z=90, root_x=90)]))
    np.testing.assert_allclose(pose.world_positions[0, 1], [0, 1, 0], atol=1e-12)
    np.testing.assert_allclose(pose.world_positions[0, 2], [0, 1, 1], atol=1e-12)
    expected = Rotation.from_euler("ZXY", [90, 90, 0], degrees=True).as_matrix()
    np.testing.assert_allclose(pose.world_rotation(0).as_matrix()[0], expected, atol=1e-12)


def test_channel_order_other_than_zxy() -> None:
    motion = chain([frame(root_z=90, root_x=90)])
    motion.channels[0] = ("Xposition", "Yposition", "Zposition", "Xrotation", "Zrotation", "Yrotation")
    # now column "root_z" (index 3) is the X angle and "root_x" (index 4) the Z angle: R = Rx(90) @ Rz(90)
    pose = forward_kinematics(motion)
    np.testing.assert_allclose(pose.world_positions[0, 2], pose.world_positions[0, 1] + [-1, 0, 0], atol=1e-12)


def test_position_channels_replace_the_offset_and_scale_applies() -> None:
    pose = forward_kinematics(chain([frame(x=2, y=3)]), scale=0.01)
    np.testing.assert_allclose(pose.world_positions[0], [[0.02, 0.03, 0], [0.03, 0.03, 0], [0.03, 0.04, 0]])


def test_angular_velocity_of_constant_spin() -> None:
    dt = 0.1
    frames = [frame(b_z=9.0 * i) for i in range(5)]  # 9 degrees per 0.1 s = pi/2 rad/s about z
    pose = forward_kinematics(chain(frames, dt))
    omega = angular_velocity(pose.local_rotation(1), dt)
    np.testing.assert_allclose(omega, np.tile([0, 0, np.pi / 2], (5, 1)), atol=1e-12)


def test_local_angular_velocity_excludes_the_parents_motion() -> None:
    dt = 0.05
    # root turns about z at 2 rad/s, b about its own x at 3 rad/s
    frames = [frame(root_z=np.degrees(2 * dt * i), b_x=np.degrees(3 * dt * i)) for i in range(6)]
    pose = forward_kinematics(chain(frames, dt))
    local = joint_angular_velocities(pose, [0, 1])
    np.testing.assert_allclose(np.linalg.norm(local, axis=2), np.tile([2.0, 3.0], (6, 1)), atol=1e-9)
    np.testing.assert_allclose(local[:, 1], np.tile([3.0, 0, 0], (6, 1)), atol=1e-9)
    world = joint_angular_velocities(pose, [1], relative_to=[-1])
    assert np.all(np.linalg.norm(world, axis=2) > 3.5)  # the world rate adds the root's turn
    # measured against the root, c (which does not rotate itself) turns with b
    via_root = joint_angular_velocities(pose, [2], relative_to=[0])
    np.testing.assert_allclose(np.linalg.norm(via_root, axis=2), 3.0, atol=1e-9)


def test_angular_velocity_edge_cases() -> None:
    assert angular_velocity(Rotation.identity(1), 0.1).shape == (1, 3)
    with pytest.raises(ValueError, match="frame_time"):
        angular_velocity(Rotation.identity(3), 0.0)


def test_local_rotations_match_scipy_intrinsic_euler() -> None:
    motion = chain([frame(root_z=10, root_x=20, root_y=30, c_z=-40, c_x=50, c_y=60)])
    quats = local_rotations(motion)
    expected_root = Rotation.from_euler("ZXY", [10, 20, 30], degrees=True)
    expected_c = Rotation.from_euler("ZXY", [-40, 50, 60], degrees=True)
    assert (Rotation.from_quat(quats[0, 0]) * expected_root.inv()).magnitude() < 1e-12
    assert (Rotation.from_quat(quats[0, 2]) * expected_c.inv()).magnitude() < 1e-12


@pytest.mark.parametrize(
    ("name", "skeleton"),
    [("genea2023_sample1.bvh", "genea2023"), ("genea2023_sample2.bvh", "genea2023"),
     ("mocapbank_sample.bvh", "mocapbank")],
)
def test_real_samples_give_a_human_sized_body(mocap_dir: Path, name: str, skeleton: str) -> None:
    motion = read_bvh(mocap_dir / name)
    skeleton_map = load_skeleton_map(skeleton)
    resolved = skeleton_map.resolve(motion)
    pose = forward_kinematics(motion, skeleton_map.scale_to_metres)
    head = pose.world_positions[:, resolved.point_indices["head"]]
    feet = pose.world_positions[:, motion.joint_index(skeleton_map.joints["left_foot"].bvh_joint)]
    # upright moments (90th percentile; the mocapbank actor also crouches), head joint above the ankle
    height = np.quantile(head[:, 1] - feet[:, 1], 0.9)
    assert 1.1 < height < 1.9, height  # metres: position channels replace offsets, cm scaled to m
    hands = hand_positions(motion, resolved, pose)
    assert hands.shape == (motion.n_frames, 6)
    shoulder_width = np.median(np.linalg.norm(hands[:, :3] - hands[:, 3:], axis=1))
    assert 0.1 < shoulder_width < 1.5
    _, omega = report_angular_velocities(motion, resolved, pose)
    assert omega.shape == (motion.n_frames, 15, 3)
    speeds = np.linalg.norm(omega, axis=2)
    assert np.all(np.isfinite(speeds))
    assert 0.005 < np.median(speeds) < 5.0  # rad/s: conversational motion


def _axis_matrix(axis: str, degrees: float) -> np.ndarray:
    c, s = np.cos(np.radians(degrees)), np.sin(np.radians(degrees))
    return {
        "X": np.array([[1, 0, 0], [0, c, -s], [0, s, c]]),
        "Y": np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]]),
        "Z": np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]),
    }[axis]


@pytest.mark.parametrize("order", ["XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX"])
def test_every_rotation_order_matches_explicit_matrix_products(order: str) -> None:
    """World positions against an independent computation: R = R_axis1 @ R_axis2 @ R_axis3 per joint."""
    rng = np.random.default_rng([ord(c) for c in order])
    channels = tuple(f"{axis}rotation" for axis in order)
    offsets = rng.normal(size=(3, 3))
    angles = rng.uniform(-180, 180, size=(4, 3, 3))  # frames, joints, channel values in listed order
    root_position = rng.normal(size=(4, 3))
    frames = np.concatenate([root_position, angles.reshape(4, 9)], axis=1)
    motion = BvhMotion(
        joint_names=["root", "b", "c"],
        parents=np.array([-1, 0, 1]),
        offsets=offsets,
        channels=[("Xposition", "Yposition", "Zposition", *channels), channels, channels],
        frame_time=0.1,
        frames=frames,
    )
    pose = forward_kinematics(motion)
    for f in range(4):
        rotation, position = np.eye(3), np.zeros(3)
        for j in range(3):
            translation = root_position[f] if j == 0 else offsets[j]
            position = position + rotation @ translation
            local = np.eye(3)
            for axis, value in zip(order, angles[f, j], strict=True):
                local = local @ _axis_matrix(axis, value)
            rotation = rotation @ local
            np.testing.assert_allclose(pose.world_positions[f, j], position, atol=1e-9)
            np.testing.assert_allclose(pose.world_rotation(j).as_matrix()[f], rotation, atol=1e-9)
