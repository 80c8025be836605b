"""TrajectoryFollower: interpolation, replace-the-future merging, limits, and every bad-input case."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gesture_motion.joint_limits import JointLimits
from gesture_sim.follower import TrajectoryCommand, TrajectoryError, TrajectoryFollower, validate_trajectory

LIMITS = JointLimits(
    names=("shoulder", "elbow", "neck"),
    lower=np.array([-2.0, 0.0, -1.0]),
    upper=np.array([1.0, 2.5, 1.0]),
    velocity=np.array([6.0, 8.0, 5.0]),
    effort=np.array([80.0, 60.0, 30.0]),
    acceleration=np.array([40.0, 60.0, 30.0]),
)
START = np.array([0.0, 0.5, 0.0])


def follower(policy: str = "clamp") -> TrajectoryFollower:
    return TrajectoryFollower(LIMITS, START, policy=policy)  # type: ignore[arg-type]


def test_holds_the_initial_pose_without_a_trajectory() -> None:
    positions, velocities = follower().sample(3.0)
    np.testing.assert_array_equal(positions, START)
    np.testing.assert_array_equal(velocities, 0.0)


def test_linear_interpolation_from_the_current_reference_and_slope_velocity() -> None:
    f = follower()
    f.set_trajectory(TrajectoryCommand(["elbow"], [1.0, 2.0], [[1.5], [1.0]]), now=0.0)
    e = LIMITS.index("elbow")
    # from the held 0.5 at t=0 to 1.5 at t=1: linear
    positions, velocities = f.sample(0.25)
    assert positions[e] == pytest.approx(0.75) and velocities[e] == pytest.approx(1.0)
    positions, velocities = f.sample(1.5)
    assert positions[e] == pytest.approx(1.25) and velocities[e] == pytest.approx(-0.5)
    # after the last point: hold it with zero velocity
    positions, velocities = f.sample(5.0)
    assert positions[e] == pytest.approx(1.0) and velocities[e] == 0.0
    assert f.end_time() == pytest.approx(2.0)


def test_cubic_hermite_reproduces_a_cubic_when_velocities_are_given() -> None:
    def curve(t: float) -> float:
        return 0.1 * t**3 - 0.2 * t + 0.5

    def slope(t: float) -> float:
        return 0.3 * t**2 - 0.2

    times = [0.0, 0.7, 1.5, 2.0]
    f = follower()
    f.set_trajectory(
        TrajectoryCommand(["elbow"], times, [[curve(t)] for t in times], [[slope(t)] for t in times]), now=0.0
    )
    e = LIMITS.index("elbow")
    for t in np.linspace(0.0, 2.0, 17):
        positions, velocities = f.sample(float(t))
        assert positions[e] == pytest.approx(curve(t), abs=1e-12)
        # at the last point the hold begins: zero velocity
        assert velocities[e] == pytest.approx(slope(t) if t < 2.0 else 0.0, abs=1e-12)


def test_a_new_trajectory_replaces_the_future_from_its_start() -> None:
    f = follower()
    s = LIMITS.index("shoulder")
    f.set_trajectory(TrajectoryCommand(["shoulder"], [1.0, 2.0, 3.0], [[0.5], [0.5], [0.5]]), now=0.0)
    old_at_half = f.sample(0.5)[0][s]
    assert old_at_half == pytest.approx(0.25)
    # at t = 0.5, a trajectory starting now: it starts from the old plan's 0.25 and drops the old points
    f.set_trajectory(TrajectoryCommand(["shoulder"], [0.5], [[-1.0]]), now=0.5)
    assert f.sample(0.5)[0][s] == pytest.approx(old_at_half)  # no jump
    assert f.sample(0.75)[0][s] == pytest.approx((0.25 - 1.0) / 2)
    assert f.sample(2.5)[0][s] == pytest.approx(-1.0)  # the old 0.5 plateau is gone


def test_a_future_start_time_keeps_the_old_plan_until_then() -> None:
    f = follower()
    s = LIMITS.index("shoulder")
    f.set_trajectory(TrajectoryCommand(["shoulder"], [2.0], [[1.0]]), now=0.0)
    f.set_trajectory(TrajectoryCommand(["shoulder"], [1.0], [[-1.0]], start_time=1.0), now=0.2)
    assert f.sample(0.5)[0][s] == pytest.approx(0.25)  # still the old ramp
    assert f.sample(1.0)[0][s] == pytest.approx(0.5)
    assert f.sample(1.5)[0][s] == pytest.approx(-0.25)  # halfway from 0.5 to -1.0
    assert f.sample(2.0)[0][s] == pytest.approx(-1.0)


def test_a_stream_of_short_chunks_follows_the_underlying_curve() -> None:
    f = follower()
    s = LIMITS.index("shoulder")

    def curve(t: float) -> float:
        return -0.5 + 0.5 * math.sin(2 * math.pi * t)

    def slope(t: float) -> float:
        return math.pi * math.cos(2 * math.pi * t)

    errors = []
    for chunk in range(40):
        now = 0.1 * chunk
        offsets = [0.02 * k for k in range(1, 16)]
        f.set_trajectory(
            TrajectoryCommand(
                ["shoulder"], offsets, [[curve(now + o)] for o in offsets], [[slope(now + o)] for o in offsets]
            ),
            now=now,
        )
        for t in np.arange(now, now + 0.1, 0.01):
            if t > 0.5:
                errors.append(f.sample(float(t))[0][s] - curve(float(t)))
    assert np.max(np.abs(errors)) < 1e-3


def test_joints_not_named_keep_their_own_plan() -> None:
    f = follower()
    f.set_trajectory(TrajectoryCommand(["shoulder", "neck"], [1.0], [[0.8, 0.4]]), now=0.0)
    f.set_trajectory(TrajectoryCommand(["elbow"], [0.5], [[2.0]]), now=0.5)
    positions, _ = f.sample(1.0)
    np.testing.assert_allclose(positions, [0.8, 2.0, 0.4])


def test_first_point_at_time_zero_jumps_there() -> None:
    f = follower()
    f.set_trajectory(TrajectoryCommand(["neck"], [0.0, 1.0], [[0.6], [0.6]]), now=2.0)
    assert f.sample(2.0)[0][LIMITS.index("neck")] == pytest.approx(0.6)


def test_clamp_policy_clamps_positions_and_velocities_with_a_warning_naming_the_joint() -> None:
    f = follower("clamp")
    result = f.set_trajectory(
        TrajectoryCommand(["elbow", "neck"], [1.0, 2.0], [[3.1, 0.0], [1.0, 0.0]], [[0.0, 9.0], [0.0, 0.0]]), now=0.0
    )
    assert result.positions[0, 0] == 2.5
    assert result.velocities is not None and result.velocities[0, 1] == 5.0
    assert any("'elbow'" in w and "3.1" in w and "clamped" in w for w in result.warnings)
    assert any("'neck'" in w and "velocity 9" in w for w in result.warnings)
    assert f.sample(1.0)[0][LIMITS.index("elbow")] == pytest.approx(2.5)


def test_reject_policy_rejects_out_of_limit_positions_and_keeps_the_old_plan() -> None:
    f = follower("reject")
    f.set_trajectory(TrajectoryCommand(["elbow"], [1.0], [[2.0]]), now=0.0)
    with pytest.raises(TrajectoryError, match=r"joint 'elbow': position 3.1 at point 0 outside \[0, 2.5\]"):
        f.set_trajectory(TrajectoryCommand(["elbow"], [1.0], [[3.1]]), now=0.5)
    assert f.sample(1.0)[0][LIMITS.index("elbow")] == pytest.approx(2.0)


def test_rounding_noise_at_a_limit_is_accepted_even_when_rejecting() -> None:
    result = validate_trajectory(TrajectoryCommand(["elbow"], [1.0], [[2.5 + 1e-9]]), LIMITS, "reject")
    assert result.positions[0, 0] == 2.5 and not result.warnings


NAN, INF = float("nan"), float("inf")


@pytest.mark.parametrize(
    ("command", "message"),
    [
        (TrajectoryCommand([], [1.0], [[]]), "names no joints"),
        (TrajectoryCommand(["elbow"], [], []), "no points"),
        (TrajectoryCommand(["elbow", "wrist"], [1.0], [[0.1, 0.2]]), "unknown joint 'wrist'"),
        (TrajectoryCommand(["elbow", "elbow"], [1.0], [[0.1, 0.2]]), "'elbow' is named twice"),
        (TrajectoryCommand(["elbow", "neck"], [1.0], [[0.1]]), "point 0 has 1 positions for 2 joints"),
        (TrajectoryCommand(["elbow"], [1.0, 2.0], [[0.1]]), "positions given for 1 of 2 points"),
        (TrajectoryCommand(["elbow"], [1.0, 2.0], [[0.1], [0.2]], [[0.0], []]), "point 1 has no velocities"),
        (TrajectoryCommand(["elbow"], [1.0], [[0.1]], [[0.0, 1.0]]), "point 0 has 2 velocities for 1 joints"),
        (TrajectoryCommand(["elbow"], [1.0], [[0.1]], (), [[1.0, 2.0]]), "2 accelerations for 1 joints"),
        (TrajectoryCommand(["elbow", "neck"], [1.0], [[0.1, NAN]]), "point 0 joint 'neck': position is nan"),
        (TrajectoryCommand(["elbow"], [1.0], [[0.1]], [[INF]]), "joint 'elbow': velocity is inf"),
        (TrajectoryCommand(["elbow"], [1.0], [[0.1]], (), [[NAN]]), "joint 'elbow': acceleration is nan"),
        (TrajectoryCommand(["elbow"], [1.0, 1.0], [[0.1], [0.2]]), "point 1: time_from_start 1 s is not after"),
        (TrajectoryCommand(["elbow"], [2.0, 1.0], [[0.1], [0.2]]), "point 1: time_from_start 1 s is not after"),
        (TrajectoryCommand(["elbow"], [-1.0], [[0.1]]), "point 0: time_from_start -1.0 s must be finite"),
        (TrajectoryCommand(["elbow"], [NAN], [[0.1]]), "time_from_start nan"),
        (TrajectoryCommand(["elbow"], [1.0], [[0.1]], start_time=INF), "start time is inf"),
    ],
)
def test_bad_trajectories_are_rejected_with_a_message_naming_the_problem(
    command: TrajectoryCommand, message: str
) -> None:
    f = follower()
    f.set_trajectory(TrajectoryCommand(["elbow"], [1.0], [[1.0]]), now=0.0)
    with pytest.raises(TrajectoryError, match=message) as raised:
        f.set_trajectory(command, now=0.5)
    assert "\n" not in str(raised.value)  # one log line
    # the plan in force is untouched
    assert f.sample(1.0)[0][LIMITS.index("elbow")] == pytest.approx(1.0)


def test_a_trajectory_that_ended_before_now_is_rejected() -> None:
    f = follower()
    with pytest.raises(TrajectoryError, match=r"ends at 2 s, 8 s before now \(10 s\)"):
        f.set_trajectory(TrajectoryCommand(["elbow"], [1.0], [[1.0]], start_time=1.0), now=10.0)
    # a start in the past that still reaches into the future is fine: it joins at its start time
    f.set_trajectory(TrajectoryCommand(["elbow"], [1.0, 3.0], [[1.0], [2.0]], start_time=9.0), now=10.0)
    assert f.sample(11.0)[0][LIMITS.index("elbow")] == pytest.approx(1.5)


def test_bad_constructor_arguments() -> None:
    with pytest.raises(ValueError, match="expected 3 values"):
        TrajectoryFollower(LIMITS, np.zeros(2))
    with pytest.raises(ValueError, match="'clamp' or 'reject'"):
        TrajectoryFollower(LIMITS, START, policy="ignore")  # type: ignore[arg-type]


@settings(max_examples=60, deadline=None)
@given(
    st.lists(st.floats(-6.0, 6.0), min_size=1, max_size=6),
    st.lists(st.floats(-20.0, 20.0), min_size=6, max_size=6),
    st.booleans(),
)
def test_samples_never_leave_the_limits(positions: list[float], velocities: list[float], hermite: bool) -> None:
    """Even with clamped knots and Hermite overshoot between them, references stay inside the limits."""
    f = follower("clamp")
    times = [0.3 * (k + 1) for k in range(len(positions))]
    f.set_trajectory(
        TrajectoryCommand(
            ["elbow"], times, [[p] for p in positions], [[v] for v in velocities[: len(positions)]] if hermite else ()
        ),
        now=0.0,
    )
    for t in np.linspace(0.0, times[-1] + 0.5, 50):
        sampled, sampled_velocity = f.sample(float(t))
        assert np.all(LIMITS.within(sampled))
        assert np.all(np.abs(sampled_velocity) <= LIMITS.velocity)
