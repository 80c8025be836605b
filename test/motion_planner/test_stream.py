"""AnimationStream: what the planner node streams (limits on every point, joins, idle, stop)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from gesture_motion.limits import check_trajectory
from motion_planner.joint_map import load_joint_map
from motion_planner.planner import AnimationStream, PlannerConfig
from motion_planner.segment_library import SegmentLibrary
from motion_planner.selection import HorizonError

CHARACTER = load_joint_map("character")


def source_speed_around(stream: AnimationStream, t0: float, t1: float) -> float:
    """Largest hinge speed (rad/s) of the source animations the planner played during [t0, t1].

    The source frames are mapped to the robot exactly as the stream maps them, without blending
    (``AnimationStream.source_joint_positions``), and differenced at the library's frame rate.
    """
    lib, history = stream.library, stream.planner.history
    best = 0.0
    for seg in history:
        if seg.end_time(lib) < t0 or seg.start_time > t1:
            continue
        first = int(max(0, np.floor((t0 - seg.start_time) / lib.frame_time) - 1))
        last = int(min(lib.frame_count[seg.index] - 1, np.ceil((t1 - seg.start_time) / lib.frame_time) + 1))
        if last > first:
            frames = stream.source_joint_positions(seg.index)[first : last + 1]
            best = max(best, float(np.abs(np.diff(frames, axis=0)).max()) / lib.frame_time)
    return best


def run_stream(lib: SegmentLibrary, seed: int, seconds: float, config: PlannerConfig | None = None,
               ) -> tuple[AnimationStream, np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    stream = AnimationStream(lib, CHARACTER, config=config or PlannerConfig(seed=seed, stochastic=bool(seed % 2)))
    start = stream.filter.positions.copy()
    steps = int(seconds * 3) + 3
    stream.update_horizon(lib.parameters[rng.integers(lib.n_segments, size=steps)],
                          np.abs(rng.normal(size=(steps, 5))), 0.0, 1 / 3)
    times, positions, velocities = [], [], []
    now = 0.0
    while now < seconds:
        if rng.random() < 0.02:  # a new horizon now and then, starting at the current time
            stream.update_horizon(lib.parameters[rng.integers(lib.n_segments, size=9)],
                                  np.abs(rng.normal(size=(9, 5))), now, 1 / 3)
        t, q, v = stream.next_points(now, 5)  # the node sends a short look-ahead, then moves on one tick
        times.append(t[0])
        positions.append(q[0])
        velocities.append(v[0])
        now = t[0] + stream.config.point_period
    return stream, np.array(times), np.vstack([start, np.array(positions)]), np.array(velocities)


@pytest.mark.slow
@settings(max_examples=6, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.integers(0, 10_000), st.sampled_from([0.3, 0.6, 1.0]))
def test_streamed_points_respect_limits_and_joins_never_outrun_the_source(make_library, seed: int,  # type: ignore[no-untyped-def]
                                                                          amplitude: float) -> None:
    lib = make_library(seed, n_takes=2, frames_per_take=150, amplitude=amplitude)
    stream, times, positions, velocities = run_stream(lib, seed, 4.0)
    dt = stream.config.point_period
    assert np.allclose(np.diff(times), dt)
    assert check_trajectory(stream.limits, positions, dt) == []
    assert np.allclose(velocities, np.diff(positions, axis=0) / dt)
    speeds = np.abs(np.diff(positions, axis=0)).max(axis=1) / dt
    joins = [seg.start_time for seg in stream.planner.history[1:] if 0.3 < seg.start_time < times[-1] - 0.3]
    assert joins, "the run should cross segment joins"
    for join in joins:
        window = (times >= join - 0.1) & (times <= join + 0.3)
        source = source_speed_around(stream, join - 0.4, join + 0.4)
        assert speeds[window].max() <= 1.5 * source + 1e-6, f"join at {join:.2f} s"


def test_the_real_library_streams_within_limits_and_join_speeds(genea_library: SegmentLibrary) -> None:
    stream, times, positions, _ = run_stream(genea_library, 3, 6.0)
    dt = stream.config.point_period
    assert check_trajectory(stream.limits, positions, dt) == []
    speeds = np.abs(np.diff(positions, axis=0)).max(axis=1) / dt
    ratios = []
    for seg in stream.planner.history[1:]:
        if 0.3 < seg.start_time < times[-1] - 0.3:
            window = (times >= seg.start_time - 0.1) & (times <= seg.start_time + 0.3)
            source = source_speed_around(stream, seg.start_time - 0.4, seg.start_time + 0.4)
            ratios.append(speeds[window].max() / source)
    assert len(ratios) >= 5 and max(ratios) <= 1.5
    assert np.abs(positions[-1] - positions[0]).max() > 0.05  # it gestures


def test_overlapping_look_ahead_windows_agree_and_50_hz_works(make_library) -> None:  # type: ignore[no-untyped-def]
    lib = make_library(7)
    stream = AnimationStream(lib, CHARACTER, config=PlannerConfig(point_period=0.02, seed=0))
    stream.update_horizon(np.tile(lib.parameters[3], (9, 1)), np.zeros((9, 5)), 0.0, 1 / 3)
    t1, q1, _ = stream.next_points(0.0, 10)
    t2, q2, _ = stream.next_points(0.05, 10)
    assert np.allclose(np.diff(t1), 0.02) and t2[0] >= 0.05 - 1e-9
    overlap = np.isin(np.round(t2, 6), np.round(t1, 6))
    assert t1[0] == pytest.approx(0.02)  # the first point is one period after the start state
    assert overlap.sum() == 8  # 0.06 .. 0.20 s are in both windows
    assert np.array_equal(q2[overlap], q1[np.isin(np.round(t1, 6), np.round(t2, 6))])


def test_without_speech_it_rests_or_idles_calmly(make_library) -> None:  # type: ignore[no-untyped-def]
    lib = make_library(8)
    rest = AnimationStream(lib, CHARACTER, config=PlannerConfig(idle_mode="rest"),
                           initial_positions=np.zeros(len(CHARACTER.joint_names)))
    _, q, _ = rest.next_points(0.0, 1200)  # 12 s with no horizon: turns to the rest pose and stays
    assert np.abs(q[-1] - CHARACTER.rest_pose).max() < 1e-3
    assert check_trajectory(rest.limits, np.vstack([np.zeros(len(q[0])), q]), 0.01) == []
    calm = AnimationStream(lib, CHARACTER, config=PlannerConfig(idle_mode="low_energy"))
    calm.next_points(0.0, 600)
    chosen = [seg.index for seg in calm.planner.history]
    # idle segments are the library's calm ones: their log velocity is below the library median
    assert np.median(lib.parameters[chosen, 1]) < np.median(lib.parameters[:, 1])


def test_stop_ramps_down_within_the_acceleration_limit_and_holds(make_library) -> None:  # type: ignore[no-untyped-def]
    lib = make_library(9, amplitude=1.0)
    stream, times, positions, velocities = run_stream(lib, 9, 2.0)
    now = times[-1] + stream.config.point_period
    stream.stop(now)
    t, q, v = stream.next_points(now, 100)
    assert t[0] == pytest.approx(now)
    path = np.vstack([positions[-1], q])
    assert check_trajectory(stream.limits, path, stream.config.point_period, initial_velocity=velocities[-1]) == []
    # slowest joint to stop: its speed / its acceleration limit, plus one step
    needed = np.max(np.abs(velocities[-1]) / stream.limits.acceleration) + 0.02
    stopped_after = np.flatnonzero(np.all(v == 0, axis=1))[0] * stream.config.point_period
    assert stopped_after <= needed + 1e-9
    assert np.all(v[round(needed / 0.01) + 1 :] == 0) and stream.stopped
    stream.resume(t[-1] + 0.01)
    _, q_after, _ = stream.next_points(t[-1] + 0.01, 50)
    assert np.abs(q_after[0] - q[-1]).max() < 0.05  # resumes from where it stopped


def test_bad_horizon_raises_and_the_stream_continues(make_library) -> None:  # type: ignore[no-untyped-def]
    lib = make_library(10)
    stream = AnimationStream(lib, CHARACTER)
    stream.next_points(0.0, 5)
    with pytest.raises(HorizonError):
        stream.update_horizon(np.full((9, 5), np.nan), np.zeros((9, 5)), 0.0, 1 / 3)
    times, _, _ = stream.next_points(0.05, 5)
    assert times[0] == pytest.approx(0.05)


def test_a_six_dof_arm_follows_the_stream_within_its_own_limits(make_library) -> None:  # type: ignore[no-untyped-def]
    arm = load_joint_map("arm6")
    lib = make_library(11, amplitude=1.0)
    stream = AnimationStream(lib, arm, config=PlannerConfig(seed=1))
    stream.update_horizon(lib.parameters[:12], np.ones((12, 5)), 0.0, 1 / 3)
    start = stream.filter.positions.copy()
    _, q, _ = stream.next_points(0.0, 300)
    assert stream.joint_names == arm.joint_names
    assert check_trajectory(arm.limits, np.vstack([start, q]), 0.01) == []
    assert np.ptp(q, axis=0).max() > 0.05


def test_speech_interrupts_idle_motion_at_once(make_library) -> None:  # type: ignore[no-untyped-def]
    lib = make_library(13)
    stream = AnimationStream(lib, CHARACTER, config=PlannerConfig(idle_mode="low_energy", seed=0))
    times, _, _ = stream.next_points(0.0, 150)  # 1.5 s of idle motion, planned ahead
    planned_until = float(times[-1])
    assert all(seg.idle for seg in stream.planner.history)
    stream.update_horizon(np.tile(lib.parameters[2], (9, 1)), np.zeros((9, 5)), planned_until, 1 / 3)
    stream.next_points(planned_until, 50)
    speech = [seg for seg in stream.planner.history if not seg.idle]
    # the first speech-driven segment starts one selection lead after the horizon reached the planner
    assert speech and speech[0].start_time <= planned_until + stream.config.selection_lead_s + 1e-9
