"""Safety figures of the executed motion, on fabricated joint-state streams that must pass and fail."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gesture_motion.character import default_limits_path, default_urdf_path
from gesture_motion.joint_limits import JointLimits, load_joint_limits
from motion_planner.executed_motion import ExecutedMotion, RunningFigures

PERIOD = 0.01  # the simulator's /joint_states period


def stream(duration: float, *curves, period: float = PERIOD) -> tuple[np.ndarray, np.ndarray]:
    t = np.arange(round(duration / period) + 1) * period
    return t, np.stack([curve(t) for curve in curves], axis=1)


def test_a_sine_within_the_limits_passes_and_the_ratio_is_its_peak_speed() -> None:
    # 0.5 rad at 1 Hz: peak speed pi rad/s, peak acceleration 2 pi^2 rad/s^2
    t, q = stream(3.0, lambda t: 0.5 * np.sin(2 * np.pi * t))
    motion = ExecutedMotion(t, q, np.array([4.0]), np.array([25.0]))
    assert motion.velocity_ratios()[0] == pytest.approx(math.pi / 4.0, rel=1e-3)
    assert motion.acceleration_ratios()[0] == pytest.approx(2 * math.pi**2 / 25.0, rel=1e-3)
    assert motion.samples_over_velocity(1.05) == 0
    assert motion.samples_over_acceleration(1.5) == 0


def test_a_two_radian_jump_in_one_sample_fails_both_floors() -> None:
    t, q = stream(1.0, lambda t: np.where(t >= 0.5, 2.0, 0.0), lambda t: 0.0 * t)
    motion = ExecutedMotion(t, q, np.array([8.0, 8.0]), np.array([60.0, 60.0]))
    ratios = motion.velocity_ratios()
    assert ratios[0] == pytest.approx(2.0 / PERIOD / 8.0)  # 25x
    assert ratios[1] == 0.0
    assert motion.acceleration_ratios()[0] == pytest.approx(2.0 / PERIOD**2 / 60.0)
    assert motion.samples_over_velocity(1.05) == 1  # only the interval holding the jump
    assert motion.samples_over_acceleration(1.5) == 2  # the start and the end of the jump


def test_acceleration_is_exact_on_a_parabola_with_uneven_stamps() -> None:
    rng = np.random.default_rng(3)
    t = np.cumsum(rng.uniform(0.004, 0.02, 200))
    q = (0.5 * 7.0 * t**2)[:, None]
    _, a = ExecutedMotion(t, q, np.array([1e3]), np.array([10.0])).accelerations()
    np.testing.assert_allclose(a[:, 0], 7.0, rtol=1e-9)


def test_differences_never_exceed_the_true_peak_on_jittered_stamps() -> None:
    # |q'| <= 1 and |q''| <= 1 for sin: a limit of exactly 1 must never be exceeded by the estimate
    rng = np.random.default_rng(0)
    t = np.cumsum(rng.uniform(0.002, 0.05, 2000))
    motion = ExecutedMotion(t, np.sin(t)[:, None], np.array([1.0]), np.array([1.0]))
    assert motion.velocity_ratios()[0] <= 1.0
    assert motion.acceleration_ratios()[0] <= 1.0
    assert motion.acceleration_ratios()[0] > 0.99  # and it does reach it


def test_a_longer_stride_averages_out_position_noise() -> None:
    rng = np.random.default_rng(1)
    t, q = stream(4.0, lambda t: 0.5 * np.sin(2 * np.pi * t))
    noisy = q + rng.normal(0.0, 3e-4, q.shape)  # a 3e-4 rad encoder noise
    limits = (np.array([4.0]), np.array([25.0]))
    assert ExecutedMotion(t, noisy, *limits).acceleration_ratios()[0] > 1.5  # noise alone fails the floor
    strided = ExecutedMotion(t, noisy, *limits, stride=5).acceleration_ratios()[0]
    assert strided == pytest.approx(2 * math.pi**2 / 25.0, rel=0.1)


def braking(t: np.ndarray, event: float = 1.0, speed: float = 2.0, deceleration: float = 10.0) -> np.ndarray:
    """Moving at ``speed``, braking at ``deceleration`` from ``event`` until still."""
    stop = speed / deceleration
    dt = np.clip(t - event, 0.0, stop)
    return np.where(t < event, speed * (t - event), speed * dt - 0.5 * deceleration * dt**2)


def test_time_to_rest_after_a_stop_at_the_deceleration_limit() -> None:
    t, q = stream(3.0, braking, lambda t: 0.0 * t)
    motion = ExecutedMotion(t, q, np.array([3.0, 3.0]), np.array([15.0, 15.0]))
    # still below 0.05 rad/s from 1.195 s: the interval starting at the last sample before that
    assert motion.time_to_rest(after=1.0) == pytest.approx(0.19, abs=PERIOD + 1e-9)
    assert motion.time_to_rest(after=1.0) <= 0.5
    assert motion.time_to_rest(after=1.0, speed_rad_s=0.5) < motion.time_to_rest(after=1.0)


def test_an_arm_that_does_not_stop_or_starts_again_never_rests() -> None:
    t, q = stream(3.0, lambda t: 2.0 * t)
    motion = ExecutedMotion(t, q, np.array([3.0]), np.array([15.0]))
    assert motion.time_to_rest(after=1.0) == math.inf
    # stops at 1.2 s, moves off again at 2.0 s (an e-stop forgotten): not at rest
    t, q = stream(3.0, lambda t: braking(t) + np.where(t > 2.0, 0.5 * (t - 2.0), 0.0))
    assert ExecutedMotion(t, q, np.array([3.0]), np.array([15.0])).time_to_rest(after=1.0) == math.inf
    # at rest only for the last 0.1 s of the recording: not shown to stay at rest
    t, q = stream(1.3, braking)
    assert ExecutedMotion(t, q, np.array([3.0]), np.array([15.0])).time_to_rest(after=1.0) == math.inf


def test_time_to_rest_needs_samples_after_the_event() -> None:
    t, q = stream(1.0, braking)
    with pytest.raises(ValueError, match=r"after t = 2\.000"):
        ExecutedMotion(t, q, np.array([3.0]), np.array([15.0])).time_to_rest(after=2.0)


def test_displacement_after_a_restart_held_and_not_held() -> None:
    held_then_moving = lambda t: 0.3 + np.where(t > 2.0, 0.2 * np.sin(t - 2.0), 0.0)  # noqa: E731
    t, q = stream(4.0, lambda t: 0.3 + 0.0 * t, held_then_moving)
    motion = ExecutedMotion(t, q, np.array([3.0, 3.0]), np.array([15.0, 15.0]))
    assert motion.displacement(start=0.5, end=2.0).max() == 0.0
    moved = motion.displacement(start=1.0)
    assert moved[0] == 0.0
    assert moved[1] == pytest.approx(0.2, rel=1e-3)  # the peak of the sine, at t = 2 + pi / 2
    assert moved.max() > 0.01
    with pytest.raises(ValueError, match="no joint states between"):
        motion.displacement(start=5.0)


def test_gaps_count_the_dropped_messages() -> None:
    t, q = stream(2.0, lambda t: 0.0 * t)
    keep = np.ones(t.size, dtype=bool)
    keep[50:53] = False  # 40 ms without a message
    keep[120] = False  # 20 ms
    motion = ExecutedMotion(t[keep], q[keep], np.array([3.0]), np.array([15.0]))
    gaps = motion.gaps()
    assert gaps.count == 2
    assert gaps.longest_s == pytest.approx(0.04)
    assert gaps.nominal_period_s == pytest.approx(PERIOD)
    assert ExecutedMotion(t, q, np.array([3.0]), np.array([15.0])).gaps().count == 0


def test_window_and_limits_of_the_character_by_joint_name() -> None:
    limits = load_joint_limits(default_urdf_path(), default_limits_path())
    names = ("right_elbow", "neck_x")
    t, q = stream(2.0, lambda t: np.where(t > 1.0, 1.0 * (t - 1.0), 0.0), lambda t: 0.0 * t)
    motion = ExecutedMotion.for_joints(t, q, names, limits)
    np.testing.assert_array_equal(motion.velocity_limits, [limits.velocity[limits.index(n)] for n in names])
    assert motion.window(end=1.0).velocity_ratios().max() == 0.0
    assert motion.window(start=1.0).velocity_ratios()[0] == pytest.approx(1.0 / limits.velocity[limits.index(names[0])])
    with pytest.raises(KeyError, match="no_such_joint"):
        ExecutedMotion.for_joints(t, q, ("right_elbow", "no_such_joint"), limits)


@pytest.mark.parametrize(("stamps", "positions", "match"), [
    (np.array([0.0, 0.01, 0.01]), np.zeros((3, 1)), r"stamps must increase: stamps\[2\]"),
    (np.array([0.0, 0.01, 0.02]), np.zeros((2, 1)), r"positions: expected shape \(3, n_joints\)"),
    (np.array([0.0, 0.01, np.nan]), np.zeros((3, 1)), r"stamps\[2\] = nan"),
    (np.array([0.0, 0.01, 0.02]), np.array([[0.0], [np.inf], [0.0]]), r"positions\[1, 0\] = inf"),
])
def test_bad_streams_are_rejected_with_the_sample_named(stamps: np.ndarray, positions: np.ndarray,
                                                        match: str) -> None:
    with pytest.raises(ValueError, match=match):
        ExecutedMotion(stamps, positions, np.array([1.0]), np.array([1.0]))


def test_bad_limits_and_stride_are_rejected() -> None:
    t, q = stream(0.1, lambda t: t, lambda t: t)
    with pytest.raises(ValueError, match=r"velocity_limits: expected 2 values"):
        ExecutedMotion(t, q, np.array([1.0]), np.array([1.0, 1.0]))
    with pytest.raises(ValueError, match=r"acceleration_limits\[1\] = 0.0"):
        ExecutedMotion(t, q, np.array([1.0, 1.0]), np.array([1.0, 0.0]))
    with pytest.raises(ValueError, match="stride"):
        ExecutedMotion(t, q, np.array([1.0, 1.0]), np.array([1.0, 1.0]), stride=0)


def test_joint_limits_without_acceleration_give_zero_ratio() -> None:
    limits = JointLimits(("j",), np.array([-1.0]), np.array([1.0]), np.array([2.0]), np.array([1.0]),
                         np.array([np.inf]))
    t, q = stream(1.0, lambda t: np.where(t > 0.5, 0.5, 0.0))
    motion = ExecutedMotion.for_joints(t, q, ("j",), limits)
    assert motion.acceleration_ratios()[0] == 0.0
    assert motion.velocity_ratios()[0] == pytest.approx(25.0)


def test_running_figures_over_blocks_equal_the_whole_stream() -> None:
    rng = np.random.default_rng(5)
    t, q = stream(6.0, lambda t: 0.8 * np.sin(9.0 * t), lambda t: np.where(t > 3.0, 0.6, 0.0))
    keep = rng.random(t.size) > 0.02  # a few dropped messages
    t, q = t[keep], q[keep]
    limits = (np.array([6.0, 6.0]), np.array([60.0, 60.0]))
    whole = ExecutedMotion(t, q, *limits)
    running = RunningFigures(*limits, nominal_period_s=PERIOD, acceleration_ratios=(1.5, 2.0))
    edges = np.sort(rng.choice(np.arange(1, t.size), size=40, replace=False))
    for block in np.split(np.arange(t.size), edges):  # blocks of 1 sample and more
        running.add(t[block], q[block])
    assert running.samples == t.size
    assert running.over_velocity == whole.samples_over_velocity(1.05) > 0
    assert running.over_acceleration[1.5] == whole.samples_over_acceleration(1.5) > 0
    assert running.over_acceleration[2.0] == whole.samples_over_acceleration(2.0)
    assert running.max_velocity_ratio == pytest.approx(whole.velocity_ratios().max())
    assert running.max_acceleration_ratio == pytest.approx(whole.acceleration_ratios().max())
    gaps = whole.gaps(nominal_period_s=PERIOD)
    assert gaps.count > 0
    assert (running.gaps, running.longest_gap_s) == (gaps.count, pytest.approx(gaps.longest_s))
    assert running.duration_s == pytest.approx(t[-1] - t[0])


def test_running_figures_do_not_difference_across_streams() -> None:
    limits = (np.array([1.0]), np.array([10.0]))
    running = RunningFigures(*limits, nominal_period_s=PERIOD)
    t, q = stream(1.0, lambda t: 0.0 * t)
    running.add(t, q)
    running.new_stream()
    running.add(t + 100.0, q + 1.0)  # a new run, elsewhere, 99 s later: no jump, no gap
    assert (running.over_velocity, running.gaps, running.max_velocity_ratio) == (0, 0, 0.0)
    with pytest.raises(ValueError, match="stamps must increase"):
        running.add(t, q)  # back in time within one stream
