"""AnimationStream's control API: rest at a per-joint speed, resume, restart without a rebuild, and the
speed governor starting afresh after a stop (issue 6, "Streaming and safety")."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest

from gesture_motion.limits import check_trajectory
from motion_planner.joint_map import load_joint_map
from motion_planner.planner import AnimationStream, PlannerConfig
from motion_planner.segment_library import SegmentLibrary
from motion_planner.selection import SegmentSelector
from motion_planner.trajectory_stream import ExecutedTrajectory, SafeStream
from motion_planner.watchdog import SafetyMode

CHARACTER = load_joint_map("character")
DT = 0.01


_LIBRARY: list[SegmentLibrary] = []


@pytest.fixture
def library(make_library: Callable[..., SegmentLibrary]) -> SegmentLibrary:
    """A small synthetic library (conftest's generator), built once for the module."""
    if not _LIBRARY:
        _LIBRARY.append(make_library(4, n_takes=2, frames_per_take=240, amplitude=0.9))
    return _LIBRARY[0]


def _horizon(lib: SegmentLibrary, start: float = 0.0) -> tuple[np.ndarray, np.ndarray, float, float]:
    rng = np.random.default_rng(3)
    means = lib.parameters[rng.integers(lib.n_segments, size=30)]
    return means, np.zeros_like(means), start, 1 / 3


def _play(stream: AnimationStream, start: float, seconds: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Points from ``start`` on, one look-ahead per tick as the node asks for them."""
    times, positions, velocities = [], [], []
    now = start
    while now < start + seconds - 1e-9:
        t, q, v = stream.next_points(now, 11)
        times.append(t[0])
        positions.append(q[0])
        velocities.append(v[0])
        now = float(t[0]) + DT
    return np.array(times), np.array(positions), np.array(velocities)


def _far_from_rest() -> np.ndarray:
    return np.clip(CHARACTER.rest_pose + 0.6, CHARACTER.limits.lower, CHARACTER.limits.upper)


@pytest.mark.parametrize("speed", [0.2, 0.7])
def test_idle_rest_moves_each_joint_at_the_rest_speed(library: SegmentLibrary, speed: float) -> None:
    """idle_mode "rest": every joint heads for its rest angle at no more than idle_speed_rad_s, and the
    joint that is farthest away moves at that speed (not at a multiple of it), then all stay at rest."""
    initial = _far_from_rest()
    stream = AnimationStream(library, CHARACTER, config=PlannerConfig(point_period=DT, idle_mode="rest",
                                                                      idle_speed_rad_s=speed),
                             initial_positions=initial)
    _, q, v = _play(stream, 0.0, 6.0)
    assert np.abs(v).max() <= speed + 1e-9
    assert np.abs(v).max() >= 0.99 * speed
    assert np.abs(q[-1] - CHARACTER.rest_pose).max() < 1e-6
    assert check_trajectory(stream.limits, np.vstack([initial, q]), DT) == []


def test_rest_on_demand_overrides_the_horizon_until_resume(library: SegmentLibrary) -> None:
    """stop -> rest(speed) goes to the rest pose at that per-joint speed although speech horizons keep
    coming; resume() plays the animation again from there."""
    stream = AnimationStream(library, CHARACTER, config=PlannerConfig(point_period=DT, seed=0),
                             initial_positions=_far_from_rest())
    stream.update_horizon(*_horizon(library))
    _play(stream, 0.0, 1.0)
    stream.stop(1.0)
    _play(stream, 1.0, 1.0)
    assert stream.stopped
    stream.rest(2.0, 0.25)
    assert stream.resting
    stream.update_horizon(*_horizon(library, 2.0))
    _, q, v = _play(stream, 2.0, 8.0)
    assert np.abs(v).max() <= 0.25 + 1e-9
    assert np.abs(q[-1] - CHARACTER.rest_pose).max() < 1e-6
    stream.resume(10.0)
    assert not stream.resting
    _, q, _ = _play(stream, 10.0, 2.0)
    assert np.abs(np.diff(q, axis=0)).max() / DT > 0.05, "no motion after the resume"
    with pytest.raises(ValueError, match="rest speed"):
        stream.rest(12.0, 0.0)


def test_restart_equals_a_freshly_built_stream(library: SegmentLibrary) -> None:
    """restart(t, q) continues exactly as a new AnimationStream started at (t, q) would (same points),
    sharing the selector instead of rebuilding it."""
    config = PlannerConfig(point_period=DT, seed=0)
    selector = SegmentSelector(library)
    stream = AnimationStream(library, CHARACTER, config=config, selector=selector)
    assert stream.planner.selector is selector
    stream.update_horizon(*_horizon(library))
    _, q, _ = _play(stream, 0.0, 1.3)
    state = q[-1].copy()
    stream.restart(1.5, state)
    fresh = AnimationStream(library, CHARACTER, config=config, start_time=1.5, initial_positions=state)
    fresh.update_horizon(*_horizon(library))
    restarted, fresh_points = _play(stream, 1.5 + DT, 2.0), _play(fresh, 1.5 + DT, 2.0)
    assert np.array_equal(restarted[0], fresh_points[0])
    assert np.array_equal(restarted[1], fresh_points[1])


def test_resume_after_a_stop_is_not_bound_by_the_old_governor(library: SegmentLibrary) -> None:
    """After stop -> standstill -> resume, the points are those of a stream started fresh at that
    standstill: nothing measured before the stop (the speed governor's window) carries over."""
    config = PlannerConfig(point_period=DT, seed=0)
    stream = AnimationStream(library, CHARACTER, config=config)
    stream.update_horizon(*_horizon(library))
    _play(stream, 0.0, 1.5)
    stream.stop(1.5)
    _, q, _ = _play(stream, 1.5, 1.0)
    assert stream.stopped
    stream.resume(2.5)
    fresh = AnimationStream(library, CHARACTER, config=config, start_time=float(2.5 - DT), initial_positions=q[-1])
    fresh.update_horizon(*_horizon(library))
    resumed, fresh_points = _play(stream, 2.5, 1.0), _play(fresh, 2.5, 1.0)
    assert np.array_equal(resumed[1], fresh_points[1])


def test_rest_after_an_estop_during_rest_still_reaches_the_rest_pose(library: SegmentLibrary) -> None:
    """REST -> ESTOP -> RELEASED -> REST (the supervisor's path when the e-stop is pressed while resting
    and no speech follows): the second REST must not stay held where the e-stop stopped the robot."""
    config = PlannerConfig(point_period=DT, seed=0)
    safe = SafeStream(lambda t, q: AnimationStream(library, CHARACTER, None, config, t, q), CHARACTER.limits, DT,
                      11, 0.0, _far_from_rest(), rest_speed_rad_s=0.4)
    schedule = [(0.0, SafetyMode.REST), (0.8, SafetyMode.ESTOP), (1.5, SafetyMode.RELEASED), (2.0, SafetyMode.REST)]
    executed = ExecutedTrajectory()
    for k in range(900):
        now = (k + 1) * DT
        mode = [m for start, m in schedule if now >= start][-1]
        safe.set_mode(mode, now)
        chunk = safe.next_chunk(now)
        if chunk is not None:
            executed.merge(chunk.times, chunk.positions)
        safe.prepare(now)
    times, positions = executed.arrays()
    held = (times > 1.2) & (times < 2.0)
    assert np.abs(np.diff(positions[held], axis=0)).max() == 0.0, "not held after the e-stop"
    assert np.abs(positions[-1] - CHARACTER.rest_pose).max() < 1e-6, "the second REST did not reach the rest pose"
    assert np.abs(np.diff(positions, axis=0)).max() / DT <= 0.4 + 1e-9
