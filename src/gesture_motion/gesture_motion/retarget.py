"""Retargeting motion capture onto the project's character by bone directions (report section 8.1).

Copying parent-relative joint rotations from one skeleton to another is exact only when both share their
rest pose and joint frames; motion-capture skeletons rarely do (GENEA's spine and clavicles carry rest
rotations, so copied rotations lean the character's torso 30 degrees forward and lift its hands to its
face). What transfers between bodies is where the bones point. :func:`retarget_to_character_angles`
therefore measures, per frame and in the source's own pelvis heading frame,

* the torso: up from the pelvis to the neck, sideways from the right to the left shoulder;
* each arm: the upper arm (shoulder -> elbow) and the forearm (elbow -> wrist) in the torso's frame;
* the head: up from the neck to the head point, forward from the head joint's orientation;

and finds the character's hinge angles that point its bones the same way: the abdomen and neck chains
(``<joint>_x -> _y -> _z``, intrinsic XYZ) from the torso's and head's frames, each shoulder chain from
the rotation that takes the character's T-pose arm (along +y on the left, -y on the right, elbow bending
forward) onto the measured upper arm with the forearm in its bending plane, the elbow from the angle
between upper arm and forearm. Wrists keep the source's relative rotation (``joint_map`` angles). Angles
are unwrapped over time and clamped into the URDF limits.

Axes: BVH is Y-up with Z forward (X to the left); the character's URDF is x forward, y left, z up
(:func:`gesture_motion.character_skeleton.bvh_to_urdf`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

from gesture_motion.character_skeleton import bvh_to_urdf

#: report joints / points whose positions the retargeting needs
NEEDED = ("pelvis", "neck", "left_shoulder", "left_elbow", "left_wrist", "right_shoulder", "right_elbow",
          "right_wrist", "left_hip", "right_hip")
#: a head point closer than this to the neck (m) gives no direction; the neck then keeps the copied rotation
MIN_HEAD_LENGTH = 0.03
#: below this length, a forearm's component across the upper arm gives no bending plane (straight arm)
STRAIGHT_ARM = 0.15


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-12)


def _frame(forward_hint: np.ndarray, up: np.ndarray) -> np.ndarray:
    """(F, 3, 3) rotations with columns x (forward), y (left), z = ``up`` (x from the hint, made orthogonal)."""
    z = _unit(up)
    x = _unit(forward_hint - np.sum(forward_hint * z, axis=-1, keepdims=True) * z)
    y = np.cross(z, x)
    return np.stack([x, y, z], axis=-1)


def _bending_planes(upper: np.ndarray, fore: np.ndarray) -> np.ndarray:
    """(F, 3) unit direction of the forearm across the upper arm; straight-arm frames keep the last one."""
    across = fore - np.sum(fore * upper, axis=-1, keepdims=True) * upper
    length = np.linalg.norm(across, axis=-1)
    out = np.empty_like(across)
    last = None
    for f in range(len(across)):
        if length[f] > STRAIGHT_ARM:
            last = across[f] / length[f]
        elif last is None:
            hint = np.array([1.0, 0.0, 0.0])  # elbow bending forward
            last = _unit(hint - np.dot(hint, upper[f]) * upper[f])
        else:  # the previous plane, made orthogonal to this frame's upper arm
            last = _unit(last - np.dot(last, upper[f]) * upper[f])
        out[f] = last
    return out


def _wrap(angles: np.ndarray) -> np.ndarray:
    return (angles + np.pi) % (2 * np.pi) - np.pi


def _xyz_angles(rotations: np.ndarray, lower: np.ndarray | None = None, upper: np.ndarray | None = None,
                ) -> np.ndarray:
    """(F, 3) intrinsic XYZ angles of (F, 3, 3) rotation matrices.

    Every rotation has two XYZ triples, (a, b, c) and (a + pi, pi - b, c + pi); per frame the one that
    leaves the hinge limits ``lower``/``upper`` (3,) least is taken (the first without limits), so a
    clamp into the limits does not turn an arm hanging down into one raised over the head.
    """
    first = Rotation.from_matrix(rotations).as_euler("XYZ")
    if lower is None or upper is None:
        return np.unwrap(first, axis=0)
    second = _wrap(first + np.array([np.pi, 0.0, np.pi]))
    second[:, 1] = _wrap(np.pi - first[:, 1])

    def excess(angles: np.ndarray) -> np.ndarray:
        return np.sum(np.maximum(lower - angles, 0.0) + np.maximum(angles - upper, 0.0), axis=1)

    return np.where((excess(second) < excess(first) - 1e-9)[:, None], second, first)


def retarget_to_character_angles(positions: dict[str, np.ndarray], head_point: np.ndarray | None,
                                 head_forward: np.ndarray | None,
                                 limits: Mapping[str, tuple[float, float]] | None = None) -> dict[str, np.ndarray]:
    """Character hinge angles ``{joint: (F,) rad}`` from source positions in the character's axes.

    ``positions``: report joint -> (F, 3) world positions in URDF axes (metres or any one unit) for every
    joint of :data:`NEEDED`; ``head_point`` (F, 3) a point on the head above the neck; ``head_forward``
    (F, 3) the direction the face points. Without them (or with the head point at the neck) the neck is
    not retargeted. ``limits``
    (``{joint: (lower, upper)}``) chooses, of the two angle triples of each 3-hinge chain, the one within them.
    """
    missing = [name for name in NEEDED if name not in positions]
    if missing:
        raise ValueError(f"retargeting needs the positions of {missing}")
    world_up = np.array([0.0, 0.0, 1.0])
    n = len(positions["pelvis"])
    lateral = positions["left_hip"] - positions["right_hip"]
    pelvis = _frame(np.cross(lateral, world_up), np.broadcast_to(world_up, (n, 3)))  # heading only
    to_pelvis = np.transpose(pelvis, (0, 2, 1))

    def local(v: np.ndarray, frame_t: np.ndarray) -> np.ndarray:
        return np.einsum("fij,fj->fi", frame_t, v)

    spine = local(positions["neck"] - positions["pelvis"], to_pelvis)
    shoulders = local(positions["left_shoulder"] - positions["right_shoulder"], to_pelvis)
    torso = _frame(np.cross(shoulders, spine), spine)  # in the pelvis frame
    angles: dict[str, np.ndarray] = {}

    def chain(rotations: np.ndarray, joint: str) -> None:
        names = [f"{joint}_{axis}" for axis in "xyz"]
        bounds = None if limits is None or not all(n in limits for n in names) else np.array([limits[n] for n in names])
        values = _xyz_angles(rotations, *(() if bounds is None else (bounds[:, 0], bounds[:, 1])))
        for k, name in enumerate(names):
            angles[name] = values[:, k]

    chain(torso, "abdomen")
    to_torso = np.einsum("fji,fjk->fik", torso, to_pelvis)  # world -> torso: torso^T pelvis^T
    for side, sign in (("left", 1.0), ("right", -1.0)):
        upper = _unit(local(positions[f"{side}_elbow"] - positions[f"{side}_shoulder"], to_torso))
        fore = _unit(local(positions[f"{side}_wrist"] - positions[f"{side}_elbow"], to_torso))
        bend = _bending_planes(upper, fore)
        # R x = bend, R y = sign * upper (the T-pose arm points along sign * y), R z = x cross y
        y_axis = sign * upper
        chain(np.stack([bend, y_axis, np.cross(bend, y_axis)], axis=-1), f"{side}_shoulder")
        angles[f"{side}_elbow"] = np.arccos(np.clip(np.sum(upper * fore, axis=-1), -1.0, 1.0))
    above = None if head_point is None else head_point - positions["neck"]
    # a head point at the neck itself (the character's own skeleton) gives no head direction
    if above is not None and head_forward is not None and np.median(np.linalg.norm(above, axis=1)) > MIN_HEAD_LENGTH:
        up = local(above, to_torso)
        forward = local(head_forward, to_torso)
        chain(_frame(forward, up), "neck")
    return angles


def source_positions(motion: Any, skeleton: Any) -> tuple[dict[str, np.ndarray], np.ndarray | None,
                                                           np.ndarray | None]:
    """Positions (URDF axes, metres) of the report joints of a BVH motion, its head point and face direction,
    for :func:`retarget_to_character_angles`; ``skeleton`` is a resolved skeleton map."""
    from gesture_motion.kinematics import forward_kinematics

    pose = forward_kinematics(motion, skeleton.skeleton.scale_to_metres)
    positions = {name: bvh_to_urdf(pose.world_positions[:, int(index)])
                 for name, index in zip(skeleton.joint_names, skeleton.joint_indices, strict=True)}
    head = skeleton.point_indices.get("head")
    if head is None:
        return positions, None, None
    head_point = bvh_to_urdf(pose.world_positions[:, int(head)])
    # the face looks along the head joint's +Z (BVH forward) as it was in the rest pose
    forward = bvh_to_urdf(Rotation.from_quat(pose.world_quaternions[:, int(head)]).apply([0.0, 0.0, 1.0]))
    return positions, head_point, forward


def angle_columns(angles: dict[str, np.ndarray], names: Sequence[str], fallback: np.ndarray) -> np.ndarray:
    """(F, H) array of ``angles`` in ``names`` order; joints not retargeted take ``fallback``'s column."""
    out = np.array(fallback, dtype=float)
    for k, name in enumerate(names):
        if name in angles:
            out[:, k] = angles[name]
    return out
