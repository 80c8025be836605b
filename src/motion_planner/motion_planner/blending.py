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

Quaternions are scipy's scalar-last ``(x, y, z, w)``; arrays are ``(..., K, 4)`` for K joints. The
quaternion algebra is written out in numpy (scipy's Rotation objects cost ~40 us each to build, too much
at 100 points/s); the tests check it against ``scipy.spatial.transform.Slerp``. The per-frame recursion of a
planned block (:func:`blend_recursion`) runs in the compiled ``_kernels.c`` when it is built; this numpy code is
its reference (``test_kernels.py``).
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Sequence

import numpy as np

from motion_planner.compiled import kernels as _kernels


def rotation_angle(quaternions: np.ndarray) -> np.ndarray:
    """angle() of section 7.4: the axis-angle angle in [0, pi] of unit quaternions (..., 4)."""
    w = np.abs(np.asarray(quaternions)[..., 3])
    xyz = _vector_norm(np.asarray(quaternions)[..., :3])
    return np.asarray(2.0 * np.arctan2(xyz, w))


def _vector_norm(vectors: np.ndarray) -> np.ndarray:
    """Euclidean norm over the last axis: the same floats as ``np.linalg.norm(v, axis=-1)`` (which computes
    exactly this) without its argument handling, a few microseconds per call at ~10 calls per point."""
    return np.sqrt(np.add.reduce(vectors * vectors, axis=-1))


def blend_step(previous: np.ndarray, desired: np.ndarray, desired_previous: np.ndarray) -> np.ndarray:
    """One frame of section 7.4 for K joints: returns ``r_t`` (K, 4) from ``r_{t-1}``, ``d_t``, ``d_{t-1}``."""
    return blend_toward(previous, desired, desired_step_angle(desired, desired_previous))


def desired_step_angle(desired: np.ndarray, desired_previous: np.ndarray) -> np.ndarray:
    """``angle(Δd_t)`` of section 7.4, ``Δd_t = d_t d̄_{t-1}``, for (..., K, 4) rotations: it depends on the
    desired animation only, so a block of frames can compute it in one call before the blend recursion."""
    return rotation_angle(quat_multiply_conjugate(desired, desired_previous))


def blend_toward(previous: np.ndarray, desired: np.ndarray, step_angle: np.ndarray) -> np.ndarray:
    """Section 7.4's ``r_t`` (K, 4) from ``r_{t-1}``, ``d_t`` and ``angle(Δd_t)`` (K,) (see :func:`blend_step`)."""
    remaining = quat_multiply_conjugate(desired, previous)  # d_t r̄_{t-1}: still to turn
    remaining_angle = rotation_angle(remaining)
    # step / remaining where there is something left to turn, else 1; clamped to [0, 1] (ufuncs with
    # ``where=`` and minimum/maximum: the floats of np.where + np.clip, several calls fewer per point)
    fraction = np.divide(step_angle, remaining_angle, out=np.ones_like(remaining_angle),
                         where=remaining_angle > 1e-12)
    fraction = np.minimum(np.maximum(fraction, 0.0), 1.0)
    # slerp(r, d; f) = (d r̄)^f r
    return quat_multiply(_power_at_angle(remaining, remaining_angle, fraction), previous)


def quat_power(q: np.ndarray, exponent: np.ndarray | float) -> np.ndarray:
    """``q^f`` for unit quaternions (..., 4) along the shortest arc: same axis, angle scaled by ``f``."""
    q = np.asarray(q, dtype=float)
    return _power_at_angle(q, rotation_angle(q), exponent)


def _power_at_angle(q: np.ndarray, angle: np.ndarray, exponent: np.ndarray | float) -> np.ndarray:
    """:func:`quat_power` of unit quaternions ``q`` whose :func:`rotation_angle` is ``angle`` (the blend
    has it already). ``angle / 2`` is the shortest arc's half angle ``atan2(|xyz|, |w|)`` to the bit (the
    halving is exact), as computed from the sign-flipped quaternion."""
    q = np.where(q[..., 3:4] < 0, -q, q)  # shortest arc
    half = angle * 0.5
    sin_half = np.sin(half)
    xyz = q[..., :3]
    axis = np.divide(xyz, sin_half[..., None], out=np.zeros_like(xyz), where=sin_half[..., None] > 1e-12)
    new_half = half * np.asarray(exponent, dtype=float)
    out = np.empty((*axis.shape[:-1], 4))
    np.multiply(axis, np.sin(new_half)[..., None], out=out[..., :3])
    out[..., 3] = np.cos(new_half)
    return out


# Hamilton product as one gather per operand: component i of a * b is sum_k sign[i, k] a[A[i, k]] b[B[i, k]],
# terms in the order of the written-out formula (x = aw bx + ax bw + ay bz - az by, ...), so the sum
# (sequential over 4 terms) is bit-identical to it; 5 numpy calls instead of ~30 (it runs ~12x per point)
_PRODUCT_A = np.array([[3, 0, 1, 2]] * 4)
_PRODUCT_B = np.array([[0, 3, 2, 1], [1, 2, 3, 0], [2, 1, 0, 3], [3, 0, 1, 2]])
_PRODUCT_SIGN = np.array([[1, 1, 1, -1], [1, -1, 1, 1], [1, 1, -1, 1], [1, -1, -1, -1]], dtype=float)
# the gathers as ``take`` of the flattened tables then a reshape: the same values as ``a[..., _PRODUCT_A]``
# in half the time (numpy's indexing with an ellipsis and a 2-d index array is the slow path)
_FLAT_A, _FLAT_B = _PRODUCT_A.ravel(), _PRODUCT_B.ravel()


def _compiled_products() -> Callable[..., None] | None:
    """The compiled products, or None (not built; or an install built before they existed: a symlinked
    development install keeps its old extension until rebuilt, and the numpy path gives the same floats)."""
    return getattr(_kernels, "quaternion_products", None)


def _signed_product(a: np.ndarray, b: np.ndarray, sign: np.ndarray, kind: int) -> np.ndarray:
    """sum_k sign[i, k] a[A[i, k]] b[B[i, k]] over (..., 4) quaternions (broadcast against each other);
    ``kind`` names ``sign`` for the compiled path (0 a b, 1 ā b, 2 a b̄), which takes operands of one shape
    (the same floats: the same products summed in the same order)."""
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    products = _compiled_products()
    if products is not None and a.shape == b.shape and a.flags.c_contiguous and b.flags.c_contiguous:
        out = np.empty(a.shape)
        products(a, b, kind, out)
        return out
    terms = a.take(_FLAT_A, axis=-1).reshape((*a.shape[:-1], 4, 4)) * b.take(_FLAT_B, axis=-1).reshape(
        (*b.shape[:-1], 4, 4))
    terms *= sign
    return np.asarray(np.add.reduce(terms, axis=-1))


def quat_multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product of scalar-last quaternions (..., 4): the rotation ``a * b`` (b applied first)."""
    return _signed_product(a, b, _PRODUCT_SIGN, 0)


# a b̄ and ā b with the conjugate's signs folded into the sign table: negating a factor negates the product
# exactly, so these are bit-identical to quat_multiply(a, quat_conjugate(b)) and quat_multiply(quat_conjugate(a), b)
_CONJUGATE_SIGN = np.array([-1.0, -1.0, -1.0, 1.0])
_PRODUCT_SIGN_CONJ_B = _PRODUCT_SIGN * _CONJUGATE_SIGN[_PRODUCT_B]
_PRODUCT_SIGN_CONJ_A = _PRODUCT_SIGN * _CONJUGATE_SIGN[_PRODUCT_A]


def quat_multiply_conjugate(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``a * conj(b)`` of scalar-last quaternions (..., 4): the rotation from ``b`` to ``a``."""
    return _signed_product(a, b, _PRODUCT_SIGN_CONJ_B, 2)


def quat_conjugate_multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``conj(a) * b`` of scalar-last quaternions (..., 4): ``b`` expressed in the frame of ``a``."""
    return _signed_product(a, b, _PRODUCT_SIGN_CONJ_A, 1)


def quat_conjugate(q: np.ndarray) -> np.ndarray:
    """Inverse of unit quaternions (..., 4)."""
    return np.asarray(q, dtype=float) * np.array([-1.0, -1.0, -1.0, 1.0])


@functools.lru_cache(maxsize=16)
def _depth_levels(parents: tuple[int, ...]) -> list[tuple[np.ndarray, np.ndarray]]:
    """Joints grouped by depth below the root(s): [(joints, their parents), ...] from depth 1 down (cached:
    one skeleton, converted at every streamed point the local step cap limits)."""
    depth: list[int] = []
    for parent in parents:
        depth.append(0 if parent < 0 else depth[parent] + 1)
    depth_array, parent_array = np.array(depth), np.array(parents)
    return [(np.flatnonzero(depth_array == d), parent_array[depth_array == d]) for d in range(1, max(depth) + 1)]


@functools.lru_cache(maxsize=16)
def _parents_and_roots(parents: tuple[int, ...]) -> tuple[np.ndarray, np.ndarray]:
    """(each joint's parent, a root its own), the roots' indices (cached like :func:`_depth_levels`)."""
    parent_array = np.array(parents, dtype=int)
    return np.maximum(parent_array, 0), np.flatnonzero(parent_array < 0)


def _parents_key(parents: Sequence[int] | np.ndarray) -> tuple[int, ...]:
    return tuple(np.asarray(parents, dtype=int).reshape(-1).tolist())


# joints are gathered with ``take`` along the joint axis: the same values as ``world[..., joints, :]``, a
# few microseconds less per call (these run several times per streamed point)
def local_to_world(local: np.ndarray, parents: Sequence[int] | np.ndarray) -> np.ndarray:
    """World rotations (..., K, 4) from parent-relative ones; ``parents[k] < k`` or -1 for a root."""
    world = np.array(local, dtype=float)  # roots: world = local
    for joints, joint_parents in _depth_levels(_parents_key(parents)):  # one product per depth level
        world[..., joints, :] = quat_multiply(world.take(joint_parents, axis=-2), world.take(joints, axis=-2))
    return world


def world_to_local(world: np.ndarray, parents: Sequence[int] | np.ndarray) -> np.ndarray:
    """Parent-relative rotations (..., K, 4) from world ones: ``local_k = world_parent^-1 world_k``."""
    world = np.asarray(world, dtype=float)
    parent_of, roots = _parents_and_roots(_parents_key(parents))
    local = quat_conjugate_multiply(world.take(parent_of, axis=-2), world)
    local[..., roots, :] = world.take(roots, axis=-2)
    return local


def limit_steps(previous: np.ndarray, new: np.ndarray, max_angle: float | np.ndarray) -> np.ndarray:
    """Rotations (K, 4) moved from ``previous`` toward ``new`` by at most ``max_angle`` each (on the geodesic)."""
    step = quat_multiply_conjugate(new, previous)
    angle = rotation_angle(step)
    limit = np.asarray(max_angle, dtype=float)  # scalar or (K,): broadcast in the comparisons
    if (angle <= limit).all():
        return np.asarray(new, dtype=float)
    fraction = np.where(angle > limit, limit / np.maximum(angle, 1e-12), 1.0)
    return quat_multiply(_power_at_angle(step, angle, fraction), previous)


def robot_view_local(world: np.ndarray, parents: Sequence[int] | np.ndarray, heading_root: int | None) -> np.ndarray:
    """Parent-relative rotations (..., K, 4) of world ones as the robot sees them: with the rotation of joint
    ``heading_root`` taken as identity (the robot's fixed pelvis when blending in "heading" space), or
    unchanged (None)."""
    if heading_root is not None:
        world = np.array(world, dtype=float)
        world[..., heading_root, :] = [0.0, 0.0, 0.0, 1.0]
    return world_to_local(world, parents)


def world_from_robot_view(local: np.ndarray, parents: Sequence[int] | np.ndarray, heading_root: int | None,
                          root_world: np.ndarray | None) -> np.ndarray:
    """World rotations (K, 4) of a robot-view pose (:func:`robot_view_local`'s inverse): joint
    ``heading_root`` keeps ``root_world`` (its tilt is not the robot's to change)."""
    world = local_to_world(local, parents)
    if heading_root is not None:
        assert root_world is not None
        world[heading_root] = root_world
    return world


def blend_recursion(world: np.ndarray, local: np.ndarray, desired: np.ndarray, step_angles: np.ndarray,
                    local_limits: np.ndarray | None, parents: Sequence[int] | np.ndarray,
                    heading_root: int | None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Section 7.4's blend over a run of n frames, the part that runs frame after frame.

    From the last streamed pose (``world``, and ``local``, its :func:`robot_view_local`), each frame ``i``
    blends toward ``desired[i]`` (K, 4) at ``step_angles[i]`` (``angle(Δd_t)``, K) with
    :func:`blend_toward`; with ``local_limits`` (n,), each joint's robot-view step is then capped at
    ``local_limits[i]`` (:func:`limit_steps`; the world pose follows the capped one). Returns the n
    robot-view poses (n, K, 4) and the last pose (world, local). Runs in the compiled kernel when it is
    built (``parents[k] < k``), else in numpy (the reference; the same floats to a few ulps).
    """
    desired = np.asarray(desired, dtype=float)
    if _kernels is not None and len(desired):
        parent_array = np.asarray(parents, dtype=np.int64).reshape(-1)
        if np.all(parent_array < np.arange(len(parent_array))):
            world_out, local_out = np.array(world, dtype=float), np.array(local, dtype=float)
            locals_out = np.empty_like(desired)
            _kernels.blend_recursion(
                world_out, local_out, np.ascontiguousarray(desired), np.ascontiguousarray(step_angles, dtype=float),
                None if local_limits is None else np.ascontiguousarray(local_limits, dtype=float), parent_array,
                -1 if heading_root is None else int(heading_root), locals_out)
            return locals_out, world_out, local_out
    return _blend_recursion_numpy(world, local, desired, step_angles, local_limits, parents, heading_root)


def _blend_recursion_numpy(world: np.ndarray, local: np.ndarray, desired: np.ndarray, step_angles: np.ndarray,
                           local_limits: np.ndarray | None, parents: Sequence[int] | np.ndarray,
                           heading_root: int | None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`blend_recursion` in numpy, frame by frame."""
    blended_locals = np.empty_like(desired)
    for i in range(len(desired)):
        blended = blend_toward(world, desired[i], step_angles[i])
        blended_local = robot_view_local(blended, parents, heading_root)
        if local_limits is not None:
            limited = limit_steps(local, blended_local, float(local_limits[i]))
            if limited is not blended_local:
                blended_local = limited
                blended = world_from_robot_view(limited, parents, heading_root,
                                                None if heading_root is None else blended[heading_root])
        world, local = blended, blended_local
        blended_locals[i] = blended_local
    return blended_locals, np.asarray(world, dtype=float), np.asarray(local, dtype=float)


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
