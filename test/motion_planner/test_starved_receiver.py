"""A receiver that is starved while the planner keeps streaming: the arm stays within its limits.

The receiver is a stock ros2_control ``joint_trajectory_controller`` (JTC) modelled ROS-free
(:class:`motion_planner.stock_jtc.StockJtc`): its control loop runs every period whatever happens to its
executor, but while the executor is starved it processes no message (they queue, keep-last, as a reliable
subscription's history) and publishes no joint state. When it runs again it processes the queue: a
message that ended before that is rejected (JTC's ``validate_trajectory_msg``), the next one replaces the
trajectory and is sampled where it is at that time, with no limit and no blend from the arm's state. The
planner is the node's session (default parameters) fed the receiver's joint states, as the node does
(:class:`motion_planner.stock_jtc.ReceiverRun`).

What is asserted is the motion the receiver commands (its ideal servo executes it, so it is what its
joint states say, measured with :mod:`motion_planner.executed_motion`): position, velocity and
acceleration within the URDF limits across the resume, and every accepted message's first command within
one period's motion at the velocity limit of the arm's state.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest

from motion_planner.joint_map import load_joint_map
from motion_planner.node_parameters import PARAMETERS, stream_session
from motion_planner.segment_library import SegmentLibrary
from motion_planner.stock_jtc import ReceiverRun, StockJtc, planner_session

DT = 0.01
CHARACTER = load_joint_map("character")
LIMITS = CHARACTER.limits
#: one period's motion at the velocity limit, per joint: the largest step an accepted message may command
STEP_RAD = LIMITS.velocity * DT


@pytest.fixture
def library(make_library: Callable[..., SegmentLibrary]) -> SegmentLibrary:
    return make_library(1, n_takes=2, frames_per_take=240, amplitude=0.9)


def _drive(library: SegmentLibrary, **parameters: object) -> ReceiverRun:
    session = planner_session(library, CHARACTER, **parameters)
    means = np.tile(np.quantile(library.parameters, 0.95, axis=0), (9, 1))
    return ReceiverRun(session, StockJtc(CHARACTER.rest_pose, LIMITS, DT), means)


def _assert_within_limits(receiver: StockJtc) -> None:
    motion = receiver.motion()
    q = motion.positions
    assert np.all(q >= LIMITS.lower - 1e-9) and np.all(q <= LIMITS.upper + 1e-9)
    velocity, acceleration = motion.velocity_ratios(), motion.acceleration_ratios()
    assert velocity.max() <= 1.0 + 1e-6, f"executed velocity {velocity.max():.2f}x the limit"
    assert acceleration.max() <= 1.0 + 1e-6, f"executed acceleration {acceleration.max():.2f}x the limit"


@pytest.mark.parametrize("starved_s", [0.15, 0.4, 1.5])
def test_a_starved_receiver_resumes_without_a_jump(library: SegmentLibrary, starved_s: float) -> None:
    """The receiver's executor does not run for ``starved_s`` from t = 2 s (its control loop does) while the
    planner streams on: when it runs again, the message it accepts starts where the arm is, and the
    executed motion stays within the limits."""
    drive = _drive(library)
    start, end = 2.0, 2.0 + starved_s
    drive.run(0.0, end + 2.0, starved=lambda t: start <= t < end - 1e-9)
    receiver = drive.receiver
    moving = np.abs(np.diff(np.array(receiver.positions)[: round(start / DT)], axis=0)).max() / DT
    assert moving > 0.5, "the test needs a moving arm when the receiver starves"
    after = [a for a in receiver.accepted if a.time >= end - 1e-9]
    assert after, "the receiver accepted nothing after it ran again"
    worst = max(receiver.accepted, key=lambda a: a.step_periods)
    assert worst.step_periods <= 1.0 + 1e-6, (
        f"an accepted message at t = {worst.time:.2f} s starts {worst.step_periods:.1f} periods of motion at the "
        f"velocity limit from the arm ({receiver.rejected} messages rejected)")
    _assert_within_limits(receiver)
    late = np.array(receiver.positions)[round((end + 1.0) / DT):]
    assert np.abs(np.diff(late, axis=0)).max() / DT > 0.1, "the arm does not move again after the resume"


def test_lost_joint_states_hold_the_arm_smoothly_while_the_receiver_runs_every_message(
        library: SegmentLibrary) -> None:
    """Only the joint states are lost (0.4 s): the receiver ran every message, so the hold it is sent (the
    state of a receiver that heard nothing since, then braking) must join what it executes without a jump;
    the arm stops, and moves again once the planner hears it."""
    drive = _drive(library)
    drive.run(0.0, 4.4, unheard=lambda t: 2.0 <= t < 2.4 - 1e-9)
    receiver = drive.receiver
    assert drive.session.closed_loop.silent_holds == 1
    worst = max(receiver.accepted, key=lambda a: a.step_periods)
    assert worst.step_periods <= 1.0 + 1e-6, f"at {worst.time:.2f} s a message steps {worst.step_periods:.2f} periods"
    _assert_within_limits(receiver)
    positions = np.array(receiver.positions)
    held = positions[round(2.35 / DT):round(2.4 / DT)]
    assert np.abs(np.diff(held, axis=0)).max() == 0.0, "the arm still moves while the planner cannot hear it"
    assert np.abs(np.diff(positions[round(3.4 / DT):], axis=0)).max() / DT > 0.1, "no motion after the hold"


def test_joint_states_back_off_the_hold_restart_from_the_measured_state(library: SegmentLibrary) -> None:
    """After a hold the arm is measured somewhere else (another controller moved it): the stream restarts from
    the measured state, its first point within one period's motion of it; measured on the hold's plan, it goes
    on without a re-plan (a restart from a lagging servo's measurement would step back by the lag)."""
    drive = _drive(library)
    drive.run(0.0, 2.0)
    drive.run(2.0, 2.3, unheard=lambda t: True)
    session = drive.session
    assert session.safe is not None and session.safe.receiver_silent
    moved = drive.receiver.command.copy()
    moved[3] = np.clip(moved[3] + 0.3, LIMITS.lower[3], LIMITS.upper[3])
    session.closed_loop.measure(2.3, moved, np.zeros_like(moved))
    chunk = session.tick(2.3)
    assert chunk is not None and not session.safe.receiver_silent and session.closed_loop.replans == 1
    assert np.all(np.abs(chunk.positions[0] - moved) <= STEP_RAD + 1e-9)
    on_plan = _drive(library)
    on_plan.run(0.0, 2.0)
    on_plan.run(2.0, 2.3, unheard=lambda t: True)
    on_plan.run(2.3, 2.5)
    assert on_plan.session.closed_loop.silent_holds == 1 and on_plan.session.closed_loop.replans == 0


def test_without_joint_states_or_under_sim_time_there_is_no_hold(library: SegmentLibrary) -> None:
    """A receiver never heard (no joint_states at all) is streamed to as before, and under use_sim_time (the
    simulator on a replay's clock) silence never holds: the hold is for a real receiver that went quiet."""
    never_heard = _drive(library)
    never_heard.run(0.0, 1.0, unheard=lambda t: True)
    assert never_heard.session.closed_loop.silent_holds == 0
    assert np.abs(np.diff(np.array(never_heard.receiver.positions), axis=0)).max() / DT > 0.1
    values = {**PARAMETERS.defaults()}
    sim = stream_session(values, library, CHARACTER, True, lambda kind, text, now: None)
    assert sim.closed_loop.silence_timeout_s is None
    real = stream_session(values, library, CHARACTER, False, lambda kind, text, now: None)
    assert real.closed_loop.silence_timeout_s == pytest.approx(values["lookahead_s"] / 2)


def test_a_receiver_that_rejects_messages_is_replanned_from_its_measured_state(library: SegmentLibrary) -> None:
    """The receiver runs and publishes, but the messages sent in 0.5 s from t = 2 s reach it after their end
    (rejected): the arm follows the last accepted message's braking tail, the closed loop re-plans from the
    measured state, and each re-plan's first point is within one period's motion of the arm's state.

    (When messages get through again, the one accepted is the latest re-plan's, up to ``replan_lag_s`` of
    motion from the arm at rest: the closed loop bounds that by ``replan_tolerance_rad``, not by one
    period; README "Safety model" gives the measured step.)"""
    drive = _drive(library)
    drive.run(0.0, 4.5, late=lambda t: 2.0 <= t < 2.5)
    assert drive.restarts, "the closed loop never re-planned"
    for t, first, arm in drive.restarts:
        step = float(np.max(np.abs(first - arm) / STEP_RAD))
        assert step <= 1.0 + 1e-6, f"the re-plan at t = {t:.2f} s starts {step:.2f} periods of motion from the arm"
    q = drive.receiver.motion().positions
    assert np.all(q >= LIMITS.lower - 1e-9) and np.all(q <= LIMITS.upper + 1e-9)
