"""A receiver that is starved while the planner keeps streaming: the arm stays within its limits.

The receiver is a stock ros2_control ``joint_trajectory_controller`` (JTC) modelled ROS-free
(:class:`StockJtc`): its control loop runs every period whatever happens to its executor, but while the
executor is starved it processes no message (they queue, keep-last, as a reliable subscription's history)
and publishes no joint state. When it runs again it processes the queue: a message that ended before
that is rejected (JTC's ``validate_trajectory_msg``), the next one replaces the trajectory and is sampled
where it is at that time, with no limit and no blend from the arm's state. The planner is the node's
session (:func:`motion_planner.node_parameters.stream_session`, default parameters) fed the receiver's
joint states, as the node does.

What is asserted is the motion the receiver commands (its ideal servo executes it, so it is what its
joint states say, measured with :mod:`motion_planner.executed_motion`): position, velocity and
acceleration within the URDF limits across the resume, and every accepted message's first command within
one period's motion at the velocity limit of the arm's state.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pytest

from motion_planner.executed_motion import ExecutedMotion
from motion_planner.joint_map import load_joint_map
from motion_planner.node_parameters import PARAMETERS, stream_session
from motion_planner.segment_library import SegmentLibrary
from motion_planner.stream_session import StreamSession
from motion_planner.trajectory_stream import Chunk

DT = 0.01
CHARACTER = load_joint_map("character")
LIMITS = CHARACTER.limits
#: one period's motion at the velocity limit, per joint: the largest step an accepted message may command
STEP_RAD = LIMITS.velocity * DT


@dataclass(frozen=True)
class Accepted:
    """A message the receiver accepted at ``time``: its first command's step from the arm's state, as a
    share of one period's motion at the velocity limit (per joint, the largest)."""

    time: float
    step_ratio: float


class StockJtc:
    """What a stock JTC (position interface, ideal servo) commands from the planner's messages (module docstring).

    Each control period :meth:`control` samples the trajectory received last at the period's time (linear
    between points, the last point held after the end; before the first point, from the command it had
    when the message arrived); JTC replaces its trajectory with every message it accepts.
    """

    def __init__(self, positions: np.ndarray, depth: int = 10) -> None:
        self.command = np.asarray(positions, dtype=float).copy()
        self.velocity = np.zeros_like(self.command)
        # (time accepted, times, positions, command then)
        self._trajectory: tuple[float, np.ndarray, np.ndarray, np.ndarray] | None = None
        self._queue: deque[Chunk] = deque(maxlen=depth)
        self.starved = False
        self.rejected = 0
        self.accepted: list[Accepted] = []
        self._pending = False  # a message accepted since the last control period
        self.times: list[float] = []
        self.positions: list[np.ndarray] = []

    def deliver(self, chunk: Chunk, now: float) -> None:
        self._queue.append(chunk)
        if not self.starved:
            self.process(now)

    def process(self, now: float) -> None:
        """Every queued message, in order: rejected when it ended before ``now``, else it is the trajectory."""
        while self._queue:
            chunk = self._queue.popleft()
            if chunk.times[-1] < now - 1e-9:
                self.rejected += 1
                continue
            self._trajectory = (now, chunk.times, chunk.positions, self.command.copy())
            self._pending = True

    def control(self, t: float) -> None:
        previous = self.command
        if self._trajectory is not None:
            accepted, times, positions, before = self._trajectory
            if t < times[0]:  # the first point is not due yet: JTC interpolates toward it from the command it had
                self.command = before + (positions[0] - before) * (t - accepted) / (times[0] - accepted)
            else:
                self.command = np.array([np.interp(t, times, positions[:, j]) for j in range(positions.shape[1])])
        if self._pending:
            self.accepted.append(Accepted(t, float(np.max(np.abs(self.command - previous) / STEP_RAD))))
            self._pending = False
        self.velocity = (self.command - previous) / DT
        self.times.append(t)
        self.positions.append(self.command.copy())

    def motion(self) -> ExecutedMotion:
        return ExecutedMotion(np.array(self.times), np.array(self.positions), LIMITS.velocity, LIMITS.acceleration)


@pytest.fixture
def library(make_library: Callable[..., SegmentLibrary]) -> SegmentLibrary:
    return make_library(1, n_takes=2, frames_per_take=240, amplitude=0.9)


def _session(library: SegmentLibrary, **parameters: object) -> StreamSession:
    values = {**PARAMETERS.defaults(), **parameters}
    session = stream_session(values, library, CHARACTER, False, lambda kind, text, now: None)
    session.observe_start_pose(CHARACTER.joint_names, CHARACTER.rest_pose.tolist())
    session.supervisor.on_estop(False, 0.0)  # the operator's release, heard at once
    session.start(0.0, 0)
    return session


@dataclass
class Drive:
    """The planner session and the receiver, one period at a time: the receiver's control loop, its joint
    state (unless starved), the planner's tick and its message, delivered at once."""

    session: StreamSession
    receiver: StockJtc
    means: np.ndarray
    #: (time, first planned point of the message sent after a closed-loop re-plan, the arm's state then)
    restarts: list[tuple[float, np.ndarray, np.ndarray]]

    def run(self, start: float, end: float, starved: Callable[[float], bool] = lambda t: False,
            late: Callable[[float], bool] = lambda t: False, unheard: Callable[[float], bool] = lambda t: False,
            ) -> None:
        """Periods from ``start`` to ``end``; ``starved(t)``: the receiver's executor does not run at t;
        ``late(t)``: the message sent at t reaches the receiver after its end (it is rejected);
        ``unheard(t)``: the joint state of t is lost on its way to the planner."""
        session, receiver = self.session, self.receiver
        for k in range(round(start / DT), round(end / DT)):
            t = round(k * DT, 9)
            if receiver.starved and not starved(t):
                receiver.starved = False
                receiver.process(t)
            receiver.starved = starved(t)
            receiver.control(t)
            if not (receiver.starved or unheard(t)):
                session.closed_loop.measure(t, receiver.command, receiver.velocity)
            if k % 20 == 0:
                session.on_horizon(self.means, np.full_like(self.means, 0.1), t, 1 / 3, t)
            replans = session.closed_loop.replans
            chunk = session.tick(t)
            session.after_send(t)
            if chunk is None:
                continue
            if session.closed_loop.replans > replans:
                self.restarts.append((t, chunk.positions[0].copy(), receiver.command.copy()))
            if late(t):
                receiver.rejected += 1  # it arrives after its last point: JTC drops it
            else:
                receiver.deliver(chunk, t)


def _drive(library: SegmentLibrary, **parameters: object) -> Drive:
    session = _session(library, **parameters)
    means = np.tile(np.quantile(library.parameters, 0.95, axis=0), (9, 1))
    return Drive(session, StockJtc(CHARACTER.rest_pose), means, [])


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
    worst = max(receiver.accepted, key=lambda a: a.step_ratio)
    assert worst.step_ratio <= 1.0 + 1e-6, (
        f"an accepted message at t = {worst.time:.2f} s starts {worst.step_ratio:.1f} periods of motion at the "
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
    worst = max(receiver.accepted, key=lambda a: a.step_ratio)
    assert worst.step_ratio <= 1.0 + 1e-6, f"a message at t = {worst.time:.2f} s steps {worst.step_ratio:.2f} periods"
    _assert_within_limits(receiver)
    positions = np.array(receiver.positions)
    held = positions[round(2.35 / DT):round(2.4 / DT)]
    assert np.abs(np.diff(held, axis=0)).max() == 0.0, "the arm still moves while the planner cannot hear it"
    assert np.abs(np.diff(positions[round(3.4 / DT):], axis=0)).max() / DT > 0.1, "no motion after the hold"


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
    assert real.closed_loop.silence_timeout_s == pytest.approx(values["lookahead_s"] - 2 * DT)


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
