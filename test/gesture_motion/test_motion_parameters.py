"""The five motion parameters of section 3.3 against hand-computed cases, the grid, and the real samples."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from gesture_motion.bvh import read_bvh
from gesture_motion.motion_parameters import (
    DEFAULT_LOG_FLOOR,
    MotionParameters,
    compute_motion_parameters,
    motion_parameters_of,
    parameters_on_grid,
    segment_parameters,
)
from gesture_motion.segmentation import Segment
from gesture_motion.skeleton import detect_skeleton_map

FLOOR = math.log(DEFAULT_LOG_FLOOR)


def two_hands(left: np.ndarray, right: np.ndarray) -> np.ndarray:
    return np.concatenate([left, right], axis=1)


def test_straight_line_at_constant_velocity() -> None:
    dt, n = 0.1, 11
    t = np.arange(n) * dt
    left = np.outer(t, [0.3, 0.4, 0.0]) + np.array([0.1, 1.0, 0.2])  # 0.5 m/s
    right = np.tile([-0.2, 1.0, 0.2], (n, 1))  # still
    for reading in ("printed", "magnitude"):
        params = compute_motion_parameters(two_hands(left, right), dt, reading=reading)
        assert params.temporal_extent_s == pytest.approx(1.0)
        assert params.log_displacement == pytest.approx(math.log(0.5))  # 0.5 m/s for 1 s
        assert params.log_velocity == pytest.approx(math.log(0.5))
        assert params.log_acceleration == pytest.approx(FLOOR)  # a = 0
        assert params.log_curvature == pytest.approx(FLOOR)  # v x a = 0


def circle(radius: float, omega: float, dt: float, n: int, plane: str = "xy") -> np.ndarray:
    angle = omega * np.arange(n) * dt
    a, b = radius * np.cos(angle), radius * np.sin(angle)
    zero = np.zeros(n)
    return np.stack([a, b, zero] if plane == "xy" else [zero, a, b], axis=1)


def test_circle_at_constant_speed() -> None:
    radius, omega, steps = 0.2, 2 * math.pi, 40  # one turn per second, sampled 40 times
    dt = 1.0 / steps
    positions = two_hands(circle(radius, omega, dt, steps + 1), np.zeros((steps + 1, 3)))
    # finite differences on a circle: chords of 2 r sin(w dt / 2), turning by w dt each step
    half = omega * dt / 2
    speed = 2 * radius * math.sin(half) / dt
    accel = 2 * speed * math.sin(half) / dt
    cross = speed * accel * math.cos(half)  # angle between v_i and a_i is 90 deg + w dt / 2
    magnitude = compute_motion_parameters(positions, dt, reading="magnitude")
    assert magnitude.log_velocity == pytest.approx(math.log(speed))
    assert magnitude.log_acceleration == pytest.approx(math.log(accel))
    assert magnitude.log_curvature == pytest.approx(math.log(cross))
    # and these are close to the continuous r w, r w^2, r^2 w^3
    assert speed == pytest.approx(radius * omega, rel=0.01)
    assert cross == pytest.approx(radius**2 * omega**3, rel=0.01)
    assert magnitude.log_displacement == pytest.approx(math.log(2 * radius))  # opposite point, sampled
    printed = compute_motion_parameters(positions, dt, reading="printed")
    # v x a always points along +z, so its mean keeps its length; mean v telescopes to ~0 (full turn)
    assert printed.log_curvature == pytest.approx(math.log(cross))
    assert printed.log_velocity == pytest.approx(FLOOR)
    assert printed.log_acceleration < magnitude.log_acceleration - 2.0


def test_cross_product_is_taken_per_hand() -> None:
    radius, omega, dt, n = 0.1, math.pi, 0.02, 26
    left, right = circle(radius, omega, dt, n, "xy"), circle(radius, omega, dt, n, "yz")
    one = compute_motion_parameters(two_hands(left, np.zeros_like(left)), dt, reading="printed")
    both = compute_motion_parameters(two_hands(left, right), dt, reading="printed")
    # left's v x a along z, right's along x: the 6-D mean has sqrt(2) times one hand's norm
    assert both.log_curvature == pytest.approx(one.log_curvature + 0.5 * math.log(2))


def test_pause_reads_the_floor_everywhere_but_in_t() -> None:
    positions = np.tile([0.1, 1.0, 0.2, -0.1, 1.0, 0.2], (16, 1))
    params = compute_motion_parameters(positions, 1 / 30, log_floor=1e-4)
    assert params.temporal_extent_s == pytest.approx(0.5)
    assert params.as_array()[1:] == pytest.approx([math.log(1e-4)] * 4)


def test_printed_velocity_telescopes_to_net_displacement_over_duration() -> None:
    rng = np.random.default_rng(3)
    positions = np.cumsum(rng.normal(0, 0.01, size=(30, 6)), axis=0)
    times = np.cumsum(rng.uniform(0.02, 0.05, size=30))  # non-uniform sampling
    printed = compute_motion_parameters(positions, times, reading="printed")
    magnitude = compute_motion_parameters(positions, times, reading="magnitude")
    # with uniform sampling the mean of v_i equals (p_n - p_1) / (t_n - t_1) exactly
    uniform = compute_motion_parameters(positions, 0.03, reading="printed")
    assert uniform.log_velocity == pytest.approx(
        math.log(np.linalg.norm(positions[-1] - positions[0]) / (29 * 0.03))
    )
    assert printed.log_velocity <= magnitude.log_velocity  # norm of mean <= mean of norms
    assert printed.log_acceleration <= magnitude.log_acceleration
    assert printed.log_curvature <= magnitude.log_curvature
    max_disp = np.max(np.linalg.norm(positions[1:] - positions[0], axis=1))
    assert printed.log_displacement == pytest.approx(math.log(max_disp))


def test_array_order_is_t_v_d_a_c() -> None:
    params = MotionParameters(temporal_extent_s=1.0, log_displacement=2.0, log_velocity=3.0,
                              log_acceleration=4.0, log_curvature=5.0)
    np.testing.assert_array_equal(params.as_array(), [1.0, 3.0, 2.0, 4.0, 5.0])
    assert MotionParameters.from_array(params.as_array()) == params


def test_short_segments_and_bad_input() -> None:
    one = compute_motion_parameters(np.zeros((1, 6)), 0.1)
    assert one.temporal_extent_s == 0.0 and one.log_velocity == pytest.approx(FLOOR)
    two = compute_motion_parameters(np.array([[0.0] * 6, [0.1] + [0.0] * 5]), 0.1)
    assert two.log_velocity == pytest.approx(math.log(1.0)) and two.log_acceleration == pytest.approx(FLOOR)
    with pytest.raises(ValueError, match="3m"):
        compute_motion_parameters(np.zeros((5, 4)), 0.1)
    with pytest.raises(ValueError, match="reading"):
        compute_motion_parameters(np.zeros((5, 6)), 0.1, reading="average")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="strictly increasing"):
        compute_motion_parameters(np.zeros((3, 6)), np.array([0.0, 0.1, 0.1]))


def test_segment_parameters_share_the_boundary_frame() -> None:
    dt = 0.1
    positions = np.zeros((10, 6))
    positions[:, 0] = np.arange(10) * 0.05  # 0.5 m/s in x
    segments = [Segment(0, 4, dt, 0.0), Segment(4, 10, dt, 0.0)]
    first, second = segment_parameters(positions, segments)
    assert first.temporal_extent_s == pytest.approx(0.4)  # frames 0..4: the segment's own duration
    assert second.temporal_extent_s == pytest.approx(0.5)  # last segment: frames 4..9
    assert first.log_velocity == pytest.approx(math.log(0.5))
    with pytest.raises(ValueError, match="outside"):
        segment_parameters(positions, [Segment(5, 12, dt, 0.0)])


def _grid_case() -> tuple[list[Segment], list[MotionParameters]]:
    dt = 0.1
    segments = [Segment(0, 5, dt, 0.0), Segment(5, 12, dt, 0.0), Segment(12, 20, dt, 0.0)]
    params = [MotionParameters.from_array([k] * 5) for k in (1.0, 2.0, 3.0)]
    return segments, params


def test_grid_takes_the_segment_at_each_step_centre() -> None:
    starts, values = parameters_on_grid(*_grid_case())  # 2.0 s at 3 steps/s -> 6 steps
    np.testing.assert_allclose(starts, np.arange(6) / 3)
    # centres 0.17 | 0.5, 0.83, 1.17 | 1.5, 1.83 s fall in segments [0, 0.5) | [0.5, 1.2) | [1.2, 2.0)
    np.testing.assert_array_equal(values[:, 0], [1, 2, 2, 2, 3, 3])


def test_grid_overlap_weighted_average() -> None:
    _, values = parameters_on_grid(*_grid_case(), method="overlap")
    # step [1/3, 2/3) overlaps segment 0 for 1/6 s and segment 1 for 1/6 s
    assert values[1, 0] == pytest.approx(1.5)
    # step [1, 4/3) overlaps segment 1 for 0.2 s and segment 2 for 2/15 s
    assert values[3, 0] == pytest.approx((2 * 0.2 + 3 * (4 / 3 - 1.2)) / (1 / 3))
    assert values[5, 0] == pytest.approx(3.0)


def test_grid_rate_duration_and_gaps() -> None:
    segments, params = _grid_case()
    starts, values = parameters_on_grid(segments, params, duration_s=3.0, steps_per_second=2.0)
    assert len(starts) == 6
    assert np.all(np.isnan(values[4:]))  # after the last segment
    with pytest.raises(ValueError, match="parameter sets"):
        parameters_on_grid(segments, params[:2])


@pytest.mark.parametrize("name", ["genea2023_sample1.bvh", "genea2023_sample2.bvh", "mocapbank_sample.bvh"])
def test_real_samples_give_sane_parameters(mocap_dir: Path, name: str) -> None:
    motion = read_bvh(mocap_dir / name)
    skeleton = detect_skeleton_map(motion)
    segments, printed = motion_parameters_of(motion, skeleton, reading="printed")
    _, magnitude = motion_parameters_of(motion, skeleton, reading="magnitude")
    p = np.stack([x.as_array() for x in printed])
    m = np.stack([x.as_array() for x in magnitude])
    assert np.all(np.isfinite(p)) and np.all(np.isfinite(m))
    np.testing.assert_allclose(p[:, 0], [s.duration_s for s in segments[:-1]] + [segments[-1].duration_s
                                                                                  - motion.frame_time])
    assert np.all(p[:, 2] == m[:, 2])  # D does not depend on the reading
    assert np.all(p[:, 1] <= m[:, 1] + 1e-9)  # |mean v| <= mean |v|
    # |p_n - p_1| <= max displacement, so V_printed <= D - log T
    assert np.all(p[:, 1] <= p[:, 2] - np.log(p[:, 0]) + 1e-9)
    assert np.all(p[:, 2] < math.log(2.0))  # hands move less than 2 m within a phase
    assert math.log(0.005) < np.median(m[:, 1]) < math.log(5.0)  # median hand speed 5 mm/s .. 5 m/s
    starts, grid = parameters_on_grid(segments, printed)
    assert len(starts) == int(motion.n_frames * motion.frame_time * 3 + 1e-9)
    assert not np.any(np.isnan(grid))


def test_position_smoothing_damps_acceleration_noise(mocap_dir: Path) -> None:
    motion = read_bvh(mocap_dir / "genea2023_sample2.bvh")
    skeleton = detect_skeleton_map(motion)
    _, raw = motion_parameters_of(motion, skeleton, reading="magnitude")
    _, smooth = motion_parameters_of(motion, skeleton, reading="magnitude", position_smoothing_s=2 / 30)
    raw_a = np.median([p.log_acceleration for p in raw])
    smooth_a = np.median([p.log_acceleration for p in smooth])
    assert smooth_a < raw_a - 0.3
    with pytest.raises(ValueError, match="position_smoothing_s"):
        motion_parameters_of(motion, skeleton, position_smoothing_s=-1.0)


def test_segments_without_hand_motion_are_merged_not_floored() -> None:
    from gesture_motion.motion_parameters import merge_undefined_segments

    dt = 1 / 30
    t = np.arange(60) * dt
    moving = np.stack([np.sin(2 * np.pi * t), np.cos(3 * t), t, t ** 2, np.sin(t), np.cos(t)], axis=1)
    positions = moving.copy()
    positions[20:41] = positions[20]  # frames 20-40 still: segment [20, 40) has zero speed
    segments = [Segment(0, 20, dt, 1.0), Segment(20, 40, dt, 0.0), Segment(40, 60, dt, 1.0)]
    with_floor = segment_parameters(positions, segments, "magnitude")
    assert with_floor[1].log_velocity == pytest.approx(np.log(1e-6))  # the sentinel the corpus must not see
    merged, count = merge_undefined_segments(positions, segments)
    assert count == 1 and [(s.start_frame, s.end_frame) for s in merged] == [(0, 40), (40, 60)]
    for reading in ("printed", "magnitude"):
        assert all(np.isfinite(p.as_array()).all() for p in segment_parameters(positions, merged, reading,
                                                                                  log_floor=None))
    with pytest.raises(ValueError, match="do not move in the whole recording"):
        merge_undefined_segments(np.zeros((60, 6)), segments)
