"""The compiled blend recursion (motion_planner/_kernels.c) computes what blending.py's numpy path computes:
the same floats to 1e-12 over real planning runs (local cap active, every blend space), and the stream built
on it streams what the numpy path streams, within the limits."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from gesture_motion import limits as limits_module
from gesture_motion.limits import check_trajectory
from motion_planner import blending, joint_map, planner
from motion_planner.blending import blend_recursion, desired_step_angle, robot_view_local
from motion_planner.joint_map import load_joint_map
from motion_planner.planner import AnimationStream, PlannerConfig, library_worlds_at
from motion_planner.segment_library import SegmentLibrary

CHARACTER = load_joint_map("character")


def _compiled_and_numpy(monkeypatch: pytest.MonkeyPatch, run: Callable[[], object]) -> tuple[object, object]:
    if blending._kernels is None:
        pytest.skip("motion_planner._kernels is not built (no C compiler at install time): only the numpy path exists")
    compiled = run()
    with monkeypatch.context() as patch:
        patch.setattr(blending, "_kernels", None)
        patch.setattr(joint_map, "_kernels", None)
        patch.setattr(planner, "_kernels", None)
        patch.setattr(limits_module, "_kernels", None)
        reference = run()
    return compiled, reference


@pytest.mark.parametrize("heading", [True, False])
@pytest.mark.parametrize("cap", [1.0, 0.3, None])
def test_compiled_blend_recursion_gives_the_numpy_floats(make_library: Callable[..., SegmentLibrary],
                                                         monkeypatch: pytest.MonkeyPatch, heading: bool,
                                                         cap: float | None) -> None:
    library = make_library(3, n_takes=2, frames_per_take=240, amplitude=0.9)
    rng = np.random.default_rng(0)
    root = int(np.flatnonzero(library.joint_parents < 0)[0])
    heading_root = root if heading else None
    # 200 frames that jump between segments (the blend has far to turn and the cap binds), from a start pose
    # of another segment
    frames = [(int(rng.integers(library.n_segments)), float(rng.uniform(0, 0.5))) for _ in range(200)]
    desired = library_worlds_at(library, frames)
    previous = library_worlds_at(library, [(i, t - 0.01) for i, t in frames])
    steps = desired_step_angle(desired, previous)
    local_steps = blending.rotation_angle(blending.quat_multiply_conjugate(
        robot_view_local(desired, library.joint_parents, heading_root),
        robot_view_local(previous, library.joint_parents, heading_root))).max(axis=-1)
    world = library_worlds_at(library, [(0, 0.0)])[0]
    local = robot_view_local(world, library.joint_parents, heading_root)
    limits = None if cap is None else cap * local_steps

    def run() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return blend_recursion(world, local, desired, steps, limits, library.joint_parents, heading_root)

    compiled, reference = _compiled_and_numpy(monkeypatch, run)
    for got, expected in zip(compiled, reference, strict=True):  # type: ignore[call-overload]
        np.testing.assert_allclose(got, expected, rtol=0, atol=1e-12)
    assert np.array_equal(world, library_worlds_at(library, [(0, 0.0)])[0])  # inputs are not written
    if cap is not None:  # the cap did bind: the capped run differs from the uncapped one
        uncapped = blend_recursion(world, local, desired, steps, None, library.joint_parents, heading_root)
        assert np.abs(uncapped[0] - compiled[0]).max() > 1e-3  # type: ignore[index]


@pytest.mark.parametrize("blend_space", ["heading", "world"])
def test_compiled_stream_streams_the_numpy_points_within_the_limits(make_library: Callable[..., SegmentLibrary],
                                                                  monkeypatch: pytest.MonkeyPatch,
                                                                  blend_space: str) -> None:
    library = make_library(1, n_takes=2, frames_per_take=240, amplitude=0.9)
    means = np.tile(np.quantile(library.parameters, 0.8, axis=0), (9, 1))
    config = PlannerConfig(point_period=0.01, blend_space=blend_space)

    def run() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        stream = AnimationStream(library, CHARACTER, None, config, 0.0)
        stream.update_horizon(means, np.full_like(means, 0.3), 0.0, 1 / 3)
        chunks = [stream.next_points(0.1 * k, 11) for k in range(60)]
        return tuple(np.concatenate([c[i] for c in chunks]) for i in range(3))  # type: ignore[return-value]

    compiled, reference = _compiled_and_numpy(monkeypatch, run)
    for got, expected in zip(compiled, reference, strict=True):  # type: ignore[call-overload]
        np.testing.assert_allclose(got, expected, rtol=0, atol=1e-12)
    times, positions, _ = compiled  # type: ignore[misc]
    later = np.concatenate([[True], times[1:] > np.maximum.accumulate(times)[:-1] + 1e-9])  # chunks overlap
    q = positions[later]
    assert np.allclose(np.diff(times[later]), 0.01)
    assert np.ptp(q, axis=0).max() > 0.2  # it gestured
    stream_limits = AnimationStream(library, CHARACTER, None, config, 0.0).limits
    assert check_trajectory(stream_limits, np.vstack([CHARACTER.rest_pose, q]), 0.01) == []


@pytest.mark.parametrize("name", ["character", "arm6"])
def test_compiled_joint_angles_are_the_numpy_ones(make_library: Callable[..., SegmentLibrary],
                                                  monkeypatch: pytest.MonkeyPatch, name: str) -> None:
    """Euler and hinge (twist) rules, signs and offsets, on a library's frames and on random rotations (twists
    past +-pi: the wrap-around)."""
    library = make_library(2, n_takes=2, frames_per_take=240)
    frames = library.local_rotations
    random = Rotation.random(len(frames) * frames.shape[1], random_state=4).as_quat().reshape(frames.shape)
    mapping = load_joint_map(name)
    for rotations in (frames, random):
        compiled, reference = _compiled_and_numpy(
            monkeypatch, lambda rotations=rotations: mapping.to_joint_positions(rotations, library.joint_names))
        np.testing.assert_allclose(compiled, reference, rtol=0, atol=1e-12)  # type: ignore[arg-type]
    assert np.abs(compiled).max() > 3.0  # type: ignore[arg-type]


def test_compiled_block_frames_and_headings_are_the_numpy_ones(make_library: Callable[..., SegmentLibrary],
                                                               monkeypatch: pytest.MonkeyPatch) -> None:
    """library_worlds_at (stored and interpolated frames, offsets past both ends) and yaw_quaternions (vertical
    headings included)."""
    library = make_library(4, n_takes=2, frames_per_take=240)
    rng = np.random.default_rng(5)
    frames = [(int(rng.integers(library.n_segments)), float(t)) for t in rng.uniform(-0.2, 2.0, 400)]
    frames += [(2, 0.0), (2, 3 * library.frame_time), (2, 99.0)]
    roots = Rotation.random(300, random_state=6).as_quat()
    roots[:3] = [[0.0, 0.0, 0.0, 1.0], [np.sqrt(0.5), 0.0, 0.0, np.sqrt(0.5)], [0.0, np.sqrt(0.5), 0.0, np.sqrt(0.5)]]
    up, forward = np.eye(3)[2], np.eye(3)[1]
    compiled, reference = _compiled_and_numpy(monkeypatch, lambda: (
        library_worlds_at(library, frames), planner.yaw_quaternions(roots, up, forward)))
    for got, expected in zip(compiled, reference, strict=True):  # type: ignore[call-overload]
        np.testing.assert_allclose(got, expected, rtol=0, atol=1e-12)
    assert np.abs(compiled[1][:, 3]).min() < 0.5  # type: ignore[index]  # headings all round


def test_compiled_blend_recursion_refuses_bad_shapes() -> None:
    if blending._kernels is None:
        pytest.skip("motion_planner._kernels is not built")
    pose = np.tile([0.0, 0.0, 0.0, 1.0], (3, 1))
    with pytest.raises(ValueError, match="parents"):
        blending._kernels.blend_recursion(pose.copy(), pose.copy(), pose[None], np.zeros((1, 3)), None,
                                          np.array([-1, 2, 0], dtype=np.int64), -1, np.empty((1, 3, 4)))
    with pytest.raises(ValueError, match="step_angles"):
        blending._kernels.blend_recursion(pose.copy(), pose.copy(), pose[None], np.zeros((2, 3)), None,
                                          np.array([-1, 0, 1], dtype=np.int64), -1, np.empty((1, 3, 4)))


@pytest.mark.parametrize("product", [blending.quat_multiply, blending.quat_conjugate_multiply,
                                     blending.quat_multiply_conjugate])
def test_compiled_quaternion_products_are_the_numpy_floats(
        monkeypatch: pytest.MonkeyPatch, product: Callable[[np.ndarray, np.ndarray], np.ndarray]) -> None:
    rng = np.random.default_rng(3)
    a, b = Rotation.random(600, random_state=rng).as_quat().reshape(30, 20, 4), rng.normal(size=(30, 20, 4))
    compiled, reference = _compiled_and_numpy(monkeypatch, lambda: product(a, b))
    np.testing.assert_array_equal(compiled, reference)  # same products, same order: the same floats
    # operands that broadcast (one pelvis per frame against every joint) take the numpy path, same result
    pelvis = a[:, :1]
    np.testing.assert_array_equal(product(pelvis, b), product(np.broadcast_to(pelvis, b.shape).copy(), b))


def test_compiled_quaternion_products_refuse_bad_shapes() -> None:
    if blending._kernels is None:
        pytest.skip("motion_planner._kernels is not built")
    with pytest.raises(ValueError, match="one shape"):
        blending._kernels.quaternion_products(np.zeros((2, 4)), np.zeros((3, 4)), 0, np.empty((2, 4)))
    with pytest.raises(ValueError, match="kind"):
        blending._kernels.quaternion_products(np.zeros((2, 4)), np.zeros((2, 4)), 5, np.empty((2, 4)))
