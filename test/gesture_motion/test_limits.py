"""The limits filter: no point ever exceeds position, velocity or acceleration limits."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gesture_motion.limits import JointLimitArrays, LimitsError, LimitsFilter, braking_speed, check_trajectory


@st.composite
def limits_and_targets(draw: st.DrawFn) -> tuple[JointLimitArrays, float, np.ndarray, np.ndarray, np.ndarray, int]:
    n = draw(st.integers(1, 4))
    seed = draw(st.integers(0, 2**31 - 1))
    rng = np.random.default_rng(seed)
    lower = rng.uniform(-3, 0, n)
    upper = lower + rng.uniform(0.05, 4, n)
    velocity = rng.uniform(0.2, 10, n)
    acceleration = rng.uniform(1, 100, n)
    dt = draw(st.sampled_from([0.005, 0.01, 0.02]))
    limits = JointLimitArrays(tuple(f"j{i}" for i in range(n)), lower, upper, velocity, acceleration)
    q0 = rng.uniform(lower, upper)
    v0 = rng.uniform(-velocity, velocity) * draw(st.sampled_from([0.0, 0.5, 1.0]))
    # a start that could not stop before a limit is infeasible for any filter: start from feasible states
    v0 = np.clip(v0, -braking_speed(q0 - lower, acceleration, dt), braking_speed(upper - q0, acceleration, dt))
    steps = draw(st.integers(20, 150))
    kind = draw(st.sampled_from(["jumps", "smooth", "noise"]))
    if kind == "jumps":  # piecewise constant targets, often outside the limits
        targets = np.repeat(rng.uniform(lower - 1, upper + 1, (steps // 10 + 1, n)), 10, axis=0)[:steps]
    elif kind == "smooth":
        t = np.arange(steps)[:, None] * dt
        targets = (lower + upper) / 2 + (upper - lower) * np.sin(2 * np.pi * rng.uniform(0.5, 5, n) * t)
    else:
        targets = rng.uniform(lower - 0.5, upper + 0.5, (steps, n))
    targets[rng.random((steps, n)) < 0.05] = np.nan  # bad values are held over
    stop_at = draw(st.integers(0, steps + 10))
    return limits, dt, q0, v0, targets, stop_at


@settings(max_examples=150, deadline=None)
@given(limits_and_targets())
def test_no_streamed_point_exceeds_any_limit(case: tuple) -> None:
    limits, dt, q0, v0, targets, stop_at = case
    filt = LimitsFilter(limits, q0, v0)
    sent = [filt.positions.copy()]
    for k, target in enumerate(targets):
        q, v = filt.stop_step(dt) if k >= stop_at else filt.step(target, dt)
        assert np.allclose(v, (q - sent[-1]) / dt)
        sent.append(q)
    assert check_trajectory(limits, np.array(sent), dt, initial_velocity=v0) == []


def test_braking_speed_stops_exactly_within_the_distance() -> None:
    dt, acceleration = 0.01, np.array([20.0])
    for distance in [0.0, 1e-4, 0.003, 0.05, 0.37, 2.0]:
        v = float(braking_speed(np.array([distance]), acceleration, dt)[0])
        travelled, speed = 0.0, v
        while speed > 0:
            travelled += speed * dt
            speed -= acceleration[0] * dt
        assert travelled <= distance + 1e-12
        # a slightly faster start would overshoot: the bound is tight
        faster, travelled = v + 1e-3, 0.0
        while faster > 0:
            travelled += faster * dt
            faster -= acceleration[0] * dt
        assert travelled > distance


def test_far_target_is_reached_without_overshoot_and_held() -> None:
    limits = JointLimitArrays(("a",), [-2.0], [2.0], [1.5], [10.0])
    filt = LimitsFilter(limits, [0.0])
    trace = [filt.step(np.array([1.0]), 0.01)[0][0] for _ in range(300)]
    assert max(trace) <= 1.0 + 1e-12
    assert trace[-1] == pytest.approx(1.0, abs=1e-9)
    # time-optimal trapezoid: 0.15 s to reach 1.5 rad/s, cruise, 0.15 s to stop: d / v_max + v_max / a = 0.82 s
    first_arrival = next(i for i, q in enumerate(trace) if abs(q - 1.0) < 1e-6)
    assert 0.80 <= first_arrival * 0.01 < 0.82 + 0.05


def test_moving_target_is_tracked_exactly_when_feasible() -> None:
    limits = JointLimitArrays(("a",), [-2.0], [2.0], [3.0], [50.0])
    t = np.arange(200) * 0.01
    targets = 0.5 * np.sin(2 * np.pi * 0.5 * t)
    filt = LimitsFilter(limits, [0.0])
    sent = np.array([filt.step(np.array([x]), 0.01)[0][0] for x in targets])
    # starting at rest the joint needs a few steps to reach the target's 1.57 rad/s, then follows exactly
    assert np.max(np.abs(sent - targets)) < 0.02
    assert np.max(np.abs(sent[30:] - targets[30:])) < 1e-9


def test_stop_ramp_decelerates_at_the_limit_then_holds() -> None:
    limits = JointLimitArrays(("a", "b"), [-10, -10], [10, 10], [4.0, 2.0], [20.0, 40.0])
    filt = LimitsFilter(limits, [0.0, 0.0], [4.0, -2.0])
    sent = [filt.positions.copy()]
    for _ in range(40):
        sent.append(filt.stop_step(0.01)[0])
    assert check_trajectory(limits, np.array(sent), 0.01, initial_velocity=[4.0, -2.0]) == []
    assert filt.at_rest
    # 4 rad/s at 20 rad/s^2 needs 0.2 s = 20 steps; joint b needs 5 steps; then the pose holds
    speeds = np.abs(np.diff(np.array(sent), axis=0)) / 0.01
    assert np.all(speeds[20:, 0] == 0) and speeds[18, 0] > 0
    assert np.all(speeds[5:, 1] == 0)


def test_start_outside_limits_is_clamped_and_bad_limits_are_named() -> None:
    limits = JointLimitArrays(("elbow",), [0.0], [2.5], [8.0], [60.0])
    assert LimitsFilter(limits, [3.0]).positions[0] == 2.5
    with pytest.raises(LimitsError, match="elbow"):
        JointLimitArrays(("elbow",), [1.0], [0.0], [8.0], [60.0])
    with pytest.raises(LimitsError, match="acceleration"):
        JointLimitArrays(("elbow",), [0.0], [1.0], [8.0], [math.inf])
    with pytest.raises(LimitsError, match="expected 1 values"):
        LimitsFilter(limits, [0.0, 1.0])
    with pytest.raises(LimitsError, match="step period"):
        LimitsFilter(limits, [0.0]).step(np.array([1.0]), 0.0)


def test_reads_the_character_limits_from_gesture_sim() -> None:
    from gesture_motion.character import default_limits_path, default_urdf_path
    from gesture_motion.joint_limits import load_joint_limits

    table = load_joint_limits(default_urdf_path(), default_limits_path())
    limits = JointLimitArrays.from_joint_limits(table, ["left_elbow", "neck_x"])
    assert limits.names == ("left_elbow", "neck_x")
    assert limits.acceleration[0] == table.acceleration[table.index("left_elbow")]
    with pytest.raises(LimitsError, match="no_such_joint"):
        JointLimitArrays.from_joint_limits(table, ["no_such_joint"])


def test_check_trajectory_names_each_kind_of_violation() -> None:
    limits = JointLimitArrays(("a", "b"), [-1.0, -1.0], [1.0, 1.0], [2.0, 2.0], [100.0, 100.0])
    dt = 0.01
    ok = np.zeros((5, 2))
    assert check_trajectory(limits, ok, dt) == []
    too_far = ok.copy()
    too_far[3, 1] = 1.001
    assert any(p.startswith("b: position") for p in check_trajectory(limits, too_far, dt))
    too_fast = np.cumsum(np.full((5, 2), 0.03), axis=0)  # 3 rad/s
    assert any(p.startswith("a: velocity 3") for p in check_trajectory(limits, too_fast, dt))
    jerk = np.array([[0.0, 0.0], [0.0, 0.0], [0.015, 0.0]])  # 0 -> 1.5 rad/s in one step = 150 rad/s^2
    assert check_trajectory(limits, jerk, dt) == ["a: acceleration 150 beyond 100 at point 2"]


@pytest.mark.parametrize("seed", range(4))
def test_a_block_of_steps_gives_the_floats_of_one_step_at_a_time(seed: int) -> None:
    """step_block (the planner's per-block path) against step: saturating targets, limits reached, a per-step
    speed cap, braking from a state faster than the cap, non-finite targets."""
    rng = np.random.default_rng(seed)
    joints = 6
    limits = JointLimitArrays(tuple(f"j{k}" for k in range(joints)), -rng.uniform(0.3, 2, joints),
                              rng.uniform(0.3, 2, joints), rng.uniform(0.5, 4, joints), rng.uniform(2, 30, joints))
    start = rng.uniform(-1, 1, joints)
    velocity = rng.uniform(-1, 1, joints)
    one, block = LimitsFilter(limits, start, velocity), LimitsFilter(limits, start, velocity)
    dt = 0.01
    for _ in range(6):
        n = int(rng.integers(1, 40))
        targets = np.cumsum(rng.normal(0, 0.05, (n, joints)), axis=0) + rng.uniform(-3, 3, joints)
        if seed == 3 and n > 2:
            targets[n // 2, 1] = math.nan  # "hold the last target": the point-by-point path
        caps = [None if rng.random() < 0.3 else float(rng.uniform(0.05, 3)) for _ in range(n)]
        expected = [one.step(targets[i], dt, caps[i]) for i in range(n)]
        positions, velocities = block.step_block(targets, dt, caps)
        assert np.array_equal(positions, np.array([q for q, _ in expected]))
        assert np.array_equal(velocities, np.array([v for _, v in expected]))
        assert np.array_equal(block.positions, one.positions) and np.array_equal(block.velocities, one.velocities)
    with pytest.raises(LimitsError, match="max_speeds"):
        block.step_block(np.zeros((2, joints)), dt, [None])
