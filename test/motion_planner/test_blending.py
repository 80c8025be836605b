"""Velocity-based blending of section 7.4 on world-space orientations."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from motion_planner.blending import (
    VelocityBlender,
    blend_step,
    local_to_world,
    quat_conjugate,
    quat_conjugate_multiply,
    quat_multiply,
    quat_multiply_conjugate,
    rotation_angle,
    world_to_local,
)


def animation(rng: np.random.Generator, n_frames: int, n_joints: int, speed: float = 2.0,
              dt: float = 1 / 30) -> np.ndarray:
    """(F, K, 4) a random smooth rotation sequence: constant angular velocity per joint plus a wobble."""
    start = Rotation.random(n_joints, random_state=int(rng.integers(1 << 30)))
    axes = rng.normal(size=(n_joints, 3))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    frames = []
    for i in range(n_frames):
        wobble = 0.3 * np.sin(0.2 * i)
        frames.append((Rotation.from_rotvec(axes * speed * dt * i * (1 + wobble)) * start).as_quat())
    return np.stack(frames)


def angle_between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return (Rotation.from_quat(a) * Rotation.from_quat(b).inv()).magnitude()


def test_follows_the_animation_exactly_when_already_on_it() -> None:
    desired = animation(np.random.default_rng(1), 60, 5)
    blender = VelocityBlender(desired[0])
    for frame in range(1, 60):
        out = blender.step(desired[frame], desired[frame - 1])
        assert np.all(angle_between(out, desired[frame]) < 1e-9)


def test_far_away_it_turns_toward_the_pose_at_the_animations_angular_speed() -> None:
    rng = np.random.default_rng(2)
    desired = animation(rng, 90, 4, speed=1.0)
    start = (Rotation.from_rotvec(rng.normal(size=(4, 3)) * 0.0 + [[2.0, 0, 0]]) * Rotation.from_quat(desired[0]))
    blender = VelocityBlender(start.as_quat())
    previous = blender.current
    caught = np.zeros(4, dtype=bool)
    for frame in range(1, 90):
        out = blender.step(desired[frame], desired[frame - 1])
        moved = angle_between(out, previous)
        animation_speed = angle_between(desired[frame], desired[frame - 1])
        remaining = angle_between(desired[frame], out)
        # while not caught up, each joint moves exactly as far as the animation does this frame
        chasing = ~caught & (remaining > 1e-9)
        assert np.allclose(moved[chasing], animation_speed[chasing], atol=1e-9)
        assert np.all(moved <= animation_speed + 1e-9)
        caught |= remaining < 1e-9
        previous = out
    assert caught.all()  # 2 rad away, the animation turns about 1 rad/s relative: caught within 3 s


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 10_000), st.floats(0.0, 3.0))
def test_never_overshoots_the_desired_pose(seed: int, step_scale: float) -> None:
    rng = np.random.default_rng(seed)
    previous = Rotation.random(6, random_state=seed).as_quat()
    desired_previous = Rotation.random(6, random_state=seed + 1).as_quat()
    step = Rotation.from_rotvec(rng.normal(size=(6, 3)) * step_scale)
    desired = (step * Rotation.from_quat(desired_previous)).as_quat()
    out = blend_step(previous, desired, desired_previous)
    before = angle_between(desired, previous)
    after = angle_between(desired, out)
    moved = angle_between(out, previous)
    # the new rotation lies on the shortest arc from the previous one to the desired one, not beyond
    assert np.all(after <= before + 1e-9)
    assert np.allclose(moved + after, before, atol=1e-7)
    assert np.all(moved <= angle_between(desired, desired_previous) + 1e-9)


def test_world_and_local_rotations_round_trip() -> None:
    parents = [-1, 0, 1, 1, 3]
    local = Rotation.random((7 * 5), random_state=3).as_quat().reshape(7, 5, 4)
    world = local_to_world(local, parents)
    back = world_to_local(world, parents)
    assert np.all(rotation_angle(
        (Rotation.from_quat(back.reshape(-1, 4)) * Rotation.from_quat(local.reshape(-1, 4)).inv()).as_quat()
    ) < 1e-9)
    # a child's world rotation is its parent's world rotation composed with its local one
    expected = Rotation.from_quat(world[:, 3]) * Rotation.from_quat(local[:, 4])
    assert np.all(angle_between(world[:, 4], expected.as_quat()) < 1e-9)


def test_numpy_slerp_matches_scipy_slerp() -> None:
    from scipy.spatial.transform import Slerp

    from motion_planner.blending import quat_multiply, quat_power

    rng = np.random.default_rng(5)
    a = Rotation.random(20, random_state=5)
    b = Rotation.random(20, random_state=6)
    fraction = rng.uniform(0, 1, 20)
    ours = quat_multiply(quat_power((b * a.inv()).as_quat(), fraction), a.as_quat())
    for k in range(20):
        pair = Rotation.from_quat(np.stack([a[k].as_quat(), b[k].as_quat()]))
        expected = Slerp([0.0, 1.0], pair)([fraction[k]])
        assert angle_between(ours[k : k + 1], expected.as_quat())[0] < 1e-9


def test_fused_conjugate_products_are_bit_identical_to_the_composed_ones() -> None:
    """The planner's per-point path uses a b̄ and ā b with the conjugate folded into the sign table; the
    streamed points must not change by a bit, zeros' signs included (exact 0/±1 components)."""
    rng = np.random.default_rng(7)
    a = rng.normal(size=(6, 15, 4))
    b = rng.normal(size=(6, 15, 4))
    a[0, :, :2] = 0.0  # exact zeros: the sign of a zero product must match too
    b[1] = [0.0, -0.0, 1.0, 0.0]
    for got, expected in ((quat_multiply_conjugate(a, b), quat_multiply(a, quat_conjugate(b))),
                          (quat_conjugate_multiply(a, b), quat_multiply(quat_conjugate(a), b))):
        assert np.array_equal(got.view(np.int64), expected.view(np.int64))
    assert np.allclose(quat_multiply_conjugate(a[0], a[0])[:, :3], 0.0)  # a ā = |a|^2 (no rotation)
