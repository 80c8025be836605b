"""Forward kinematics and joint angular velocities of BVH motion (report sections 2.1-2.2).

Conventions (those of BVH, see :mod:`gesture_motion.bvh`):

* a joint's local rotation is the product of its rotation channels in the order listed, as *intrinsic*
  rotations: channels ``Zrotation Xrotation Yrotation`` with angles (z, x, y) give
  ``R_local = Rz(z) @ Rx(x) @ Ry(y)`` = ``Rotation.from_euler("ZXY", [z, x, y], degrees=True)``;
* a joint's local translation is its OFFSET, with the components that have position channels replaced by
  the channel values;
* world transforms compose from the root down: ``R_world[j] = R_world[parent] @ R_local[j]`` and
  ``p_world[j] = p_world[parent] + R_world[parent] @ t_local[j]``.

Angular velocity (section 2.2's omega_j) is computed from the rotation between consecutive frames,
``dR = R[i-1]^-1 @ R[i]``, as ``omega[i] = rotvec(dR) / dt`` (rad/s, expressed in the joint's own frame at
frame i-1; its norm is the same in any frame). The report's omega_j is the *joint's* angular velocity,
i.e. of the joint's rotation relative to its parent, so :func:`report_angular_velocities` uses the
local (parent-relative, or ``relative_to``-relative, see :mod:`gesture_motion.skeleton`) rotations, not
the world ones (a world angular velocity would count a shoulder turn again in the elbow and wrist).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from gesture_motion.bvh import BvhMotion
from gesture_motion.skeleton import ResolvedSkeleton, SkeletonMap

_AXIS_INDEX = {"X": 0, "Y": 1, "Z": 2}


@dataclass
class Pose:
    """World and local transforms of every joint in every frame (positions scaled by ``scale``)."""

    joint_names: list[str]
    parents: np.ndarray
    #: (F, J, 3) joint positions in the world frame
    world_positions: np.ndarray
    #: (F, J, 4) world orientations, scipy quaternions (x, y, z, w)
    world_quaternions: np.ndarray
    #: (F, J, 4) local (parent-relative) orientations, scipy quaternions (x, y, z, w)
    local_quaternions: np.ndarray
    #: (F, E, 3) End Site positions in the world frame
    end_site_positions: np.ndarray
    frame_time: float

    @property
    def n_frames(self) -> int:
        return int(self.world_positions.shape[0])

    def world_rotation(self, joint: int) -> Rotation:
        """World orientation of one joint over all frames (a stack of F rotations)."""
        return Rotation.from_quat(self.world_quaternions[:, joint])

    def local_rotation(self, joint: int) -> Rotation:
        """Parent-relative orientation of one joint over all frames."""
        return Rotation.from_quat(self.local_quaternions[:, joint])

    def relative_rotation(self, joint: int, relative_to: int) -> Rotation:
        """Orientation of ``joint`` in the frame of ``relative_to`` (-1: the world frame)."""
        if relative_to < 0:
            return self.world_rotation(joint)
        if relative_to == int(self.parents[joint]):
            return self.local_rotation(joint)
        return self.world_rotation(relative_to).inv() * self.world_rotation(joint)


def local_rotations(motion: BvhMotion) -> np.ndarray:
    """(F, J, 4) local rotations of every joint as quaternions (x, y, z, w), from the Euler channels."""
    quats = np.empty((motion.n_frames, motion.n_joints, 4))
    for j, (channels, start) in enumerate(zip(motion.channels, motion.channel_starts, strict=True)):
        columns = [start + k for k, name in enumerate(channels) if name.endswith("rotation")]
        sequence = "".join(name[0] for name in channels if name.endswith("rotation"))
        # upper-case sequence = intrinsic rotations, as BVH applies them
        quats[:, j] = Rotation.from_euler(sequence, motion.frames[:, columns], degrees=True).as_quat()
    return quats


def local_translations(motion: BvhMotion) -> np.ndarray:
    """(F, J, 3) local translations in file units: OFFSET, with position channels replacing components."""
    translations = np.broadcast_to(motion.offsets, (motion.n_frames, motion.n_joints, 3)).copy()
    for j, (channels, start) in enumerate(zip(motion.channels, motion.channel_starts, strict=True)):
        for k, name in enumerate(channels):
            if name.endswith("position"):
                translations[:, j, _AXIS_INDEX[name[0]]] = motion.frames[:, start + k]
    return translations


def forward_kinematics(motion: BvhMotion, scale: float = 1.0) -> Pose:
    """World positions (file units times ``scale``) and orientations of all joints, vectorised over frames."""
    local_q = local_rotations(motion)
    translations = local_translations(motion) * scale
    n_frames, n_joints = motion.n_frames, motion.n_joints
    world_q = np.empty_like(local_q)
    world_p = np.empty((n_frames, n_joints, 3))
    world_rot: list[Rotation] = []
    for j in range(n_joints):
        local = Rotation.from_quat(local_q[:, j])
        parent = int(motion.parents[j])
        if parent < 0:
            rotation = local
            world_p[:, j] = translations[:, j]
        else:
            rotation = world_rot[parent] * local
            world_p[:, j] = world_p[:, parent] + world_rot[parent].apply(translations[:, j])
        world_rot.append(rotation)
        world_q[:, j] = rotation.as_quat()
    end_sites = np.empty((n_frames, len(motion.end_site_parents), 3))
    for e, parent in enumerate(motion.end_site_parents):
        end_sites[:, e] = world_p[:, parent] + world_rot[parent].apply(motion.end_site_offsets[e] * scale)
    return Pose(
        joint_names=list(motion.joint_names),
        parents=motion.parents.copy(),
        world_positions=world_p,
        world_quaternions=world_q,
        local_quaternions=local_q,
        end_site_positions=end_sites,
        frame_time=motion.frame_time,
    )


def angular_velocity(rotations: Rotation, frame_time: float) -> np.ndarray:
    """(F, 3) angular velocity in rad/s of a stack of F orientations sampled every ``frame_time`` s.

    Backward differences: ``omega[i] = rotvec(R[i-1]^-1 R[i]) / dt`` for i >= 1 (in the rotating frame);
    frame 0 repeats frame 1 so the output has one row per frame. The shortest rotation between frames is
    taken, so the result is exact for turns below 180 degrees per frame.
    """
    if frame_time <= 0:
        raise ValueError(f"frame_time must be positive, got {frame_time}")
    n = len(rotations)
    omega = np.zeros((n, 3))
    if n < 2:
        return omega
    omega[1:] = (rotations[:-1].inv() * rotations[1:]).as_rotvec() / frame_time
    omega[0] = omega[1]
    return omega


def joint_angular_velocities(
    pose: Pose, joints: Sequence[int] | np.ndarray, relative_to: Sequence[int] | np.ndarray | None = None
) -> np.ndarray:
    """(F, K, 3) angular velocities (rad/s) of the rotations of ``joints`` relative to ``relative_to``.

    ``relative_to`` defaults to each joint's parent (the local rotation); -1 means the world frame.
    """
    if relative_to is None:
        relative_to = [int(pose.parents[j]) for j in joints]
    if len(relative_to) != len(joints):
        raise ValueError(f"relative_to has {len(relative_to)} entries for {len(joints)} joints")
    out = np.empty((pose.n_frames, len(joints), 3))
    for k, (j, rel) in enumerate(zip(joints, relative_to, strict=True)):
        out[:, k] = angular_velocity(pose.relative_rotation(int(j), int(rel)), pose.frame_time)
    return out


def _resolve(motion: BvhMotion, skeleton: SkeletonMap | ResolvedSkeleton) -> ResolvedSkeleton:
    return skeleton.resolve(motion) if isinstance(skeleton, SkeletonMap) else skeleton


def report_angular_velocities(
    motion: BvhMotion, skeleton: SkeletonMap | ResolvedSkeleton, pose: Pose | None = None
) -> tuple[ResolvedSkeleton, np.ndarray]:
    """omega_j of section 2.2 for the report joints the skeleton provides: (resolved skeleton, (F, K, 3)).

    The resolved skeleton gives the joint names (``joint_names``) and weights u_j (``weights``) in the
    order of the K columns.
    """
    resolved = _resolve(motion, skeleton)
    pose = forward_kinematics(motion, resolved.skeleton.scale_to_metres) if pose is None else pose
    omega = joint_angular_velocities(pose, resolved.joint_indices, resolved.relative_indices)
    return resolved, omega


def hand_positions(
    motion: BvhMotion, skeleton: SkeletonMap | ResolvedSkeleton, pose: Pose | None = None
) -> np.ndarray:
    """(F, 6) world positions in metres of the left then the right hand: p_i of section 3.3.

    ``pose`` must have been computed with ``scale=skeleton.scale_to_metres`` if given.
    """
    resolved = _resolve(motion, skeleton)
    pose = forward_kinematics(motion, resolved.skeleton.scale_to_metres) if pose is None else pose
    left = pose.world_positions[:, resolved.point_indices["left_hand"]]
    right = pose.world_positions[:, resolved.point_indices["right_hand"]]
    return np.concatenate([left, right], axis=1)
