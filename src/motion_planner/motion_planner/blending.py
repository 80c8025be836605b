"""Velocity-based blending of the animation stream (Levine 2009, section 7.4).

For each joint, with previous streamed rotation ``r_{t-1}``, desired rotation ``d_t`` (the selected
segment's frame) and the desired animation's own frame-to-frame rotation ``Δd_t = d_t d̄_{t-1}``::

    r_t = slerp(r_{t-1}, d_t; angle(Δd_t) / angle(d_t r̄_{t-1}))        (section 7.4)

with the interpolation fraction clamped to ``[0, 1]`` (1 when ``r_{t-1}`` already equals ``d_t``). The
joint therefore turns at the desired animation's angular speed, straight toward the desired pose, and
never past it. As the report recommends, the blend runs on *world-space* orientations (each joint's
rotation composed down the skeleton from the pelvis), which keeps the "feel" of the desired motion even
when the current pose differs from the segment's start; :func:`world_to_local` converts the result back to
parent-relative rotations for output.

Quaternions are scipy's scalar-last ``(x, y, z, w)``; arrays are ``(..., K, 4)`` for K joints.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from scipy.spatial.transform import Rotation


def rotation_angle(quaternions: np.ndarray) -> np.ndarray:
    """angle() of section 7.4: the axis-angle angle in [0, pi] of unit quaternions (..., 4)."""
    w = np.abs(np.asarray(quaternions)[..., 3])
    xyz = np.linalg.norm(np.asarray(quaternions)[..., :3], axis=-1)
    return np.asarray(2.0 * np.arctan2(xyz, w))


def blend_step(previous: np.ndarray, desired: np.ndarray, desired_previous: np.ndarray) -> np.ndarray:
    """One frame of section 7.4 for K joints: returns ``r_t`` (K, 4) from ``r_{t-1}``, ``d_t``, ``d_{t-1}``."""
    r_prev = Rotation.from_quat(previous)
    d_now = Rotation.from_quat(desired)
    d_prev = Rotation.from_quat(desired_previous)
    step_angle = (d_now * d_prev.inv()).magnitude()  # angle(Δd_t): the animation's own rotation this frame
    remaining = d_now * r_prev.inv()  # rotation still separating the stream from the desired pose
    remaining_angle = remaining.magnitude()
    with np.errstate(divide="ignore", invalid="ignore"):
        fraction = np.where(remaining_angle > 1e-12, step_angle / remaining_angle, 1.0)
    fraction = np.clip(fraction, 0.0, 1.0)
    # slerp(r, d; f) = (d r̄)^f r: scale the remaining rotation vector by f
    blended = Rotation.from_rotvec(remaining.as_rotvec() * fraction[:, None]) * r_prev
    return np.asarray(blended.as_quat())


def local_to_world(local: np.ndarray, parents: Sequence[int]) -> np.ndarray:
    """World rotations (..., K, 4) from parent-relative ones; ``parents[k] < k`` or -1 for a root."""
    local = np.asarray(local, dtype=float)
    world = np.empty_like(local)
    flat_local = local.reshape(-1, local.shape[-2], 4)
    flat_world = world.reshape(-1, local.shape[-2], 4)
    for k, parent in enumerate(parents):
        if parent < 0:
            flat_world[:, k] = flat_local[:, k]
        else:
            parent_rotation = Rotation.from_quat(flat_world[:, parent])
            flat_world[:, k] = (parent_rotation * Rotation.from_quat(flat_local[:, k])).as_quat()
    return world


def world_to_local(world: np.ndarray, parents: Sequence[int]) -> np.ndarray:
    """Parent-relative rotations (..., K, 4) from world ones: ``local_k = world_parent^-1 world_k``."""
    world = np.asarray(world, dtype=float)
    local = np.empty_like(world)
    flat_world = world.reshape(-1, world.shape[-2], 4)
    flat_local = local.reshape(-1, world.shape[-2], 4)
    for k, parent in enumerate(parents):
        if parent < 0:
            flat_local[:, k] = flat_world[:, k]
        else:
            flat_local[:, k] = (Rotation.from_quat(flat_world[:, parent]).inv()
                                * Rotation.from_quat(flat_world[:, k])).as_quat()
    return local


class VelocityBlender:
    """Streams world orientations that follow a desired animation by section 7.4's velocity-based blend.

    Call :meth:`step` once per output frame with the desired world rotations of that frame; pass
    ``new_segment=True`` on the first frame of a newly inserted segment, so that the jump between the
    old and the new desired animation is not mistaken for animation velocity (``Δd`` then uses the new
    segment's own first step, given as ``desired_previous``).
    """

    def __init__(self, initial_world: np.ndarray) -> None:
        self.current = np.asarray(initial_world, dtype=float).copy()
        self._desired_previous: np.ndarray | None = None

    def step(self, desired: np.ndarray, desired_previous: np.ndarray | None = None) -> np.ndarray:
        """Next world rotations (K, 4). ``desired_previous`` defaults to the last call's ``desired``."""
        desired = np.asarray(desired, dtype=float)
        if desired_previous is None:
            desired_previous = self._desired_previous if self._desired_previous is not None else desired
        self.current = blend_step(self.current, desired, desired_previous)
        self._desired_previous = desired
        return self.current.copy()

    def reset(self, world: np.ndarray) -> None:
        self.current = np.asarray(world, dtype=float).copy()
        self._desired_previous = None
