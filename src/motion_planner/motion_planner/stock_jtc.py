"""What a stock ros2_control ``joint_trajectory_controller`` (JTC) commands from the planner's stream, ROS-free.

ros2_control cannot be installed here; :mod:`motion_planner.jtc_conformance` has JTC's message checks, this
module its execution, as far as the planner's safety depends on it (``joint_trajectory_controller.cpp``
``topic_callback`` / ``update`` and ``trajectory.cpp`` ``Trajectory::sample``, branch kilted): a message that
ended before it is processed is dropped (``validate_trajectory_msg``); an accepted one replaces the
trajectory and is sampled where it is at the control period's time -- a message stamped in the past jumps
straight there, with no limit and no blend from the arm's state -- and before its first point JTC
interpolates toward it from the state it had when the message arrived. After the last point it holds.

:class:`StockJtc` models one with a position interface and an ideal servo (its command is the executed
motion): its control loop runs every period whatever happens to its executor; while the executor is
``starved`` it processes no message (they queue, keep-last ``depth``, as a reliable subscription's history)
and publishes no joint state. :class:`ReceiverRun` drives the planner node's session
(:class:`motion_planner.stream_session.StreamSession`) against it as the node would: the receiver's joint
state in, one tick per period, the message out, with faults on the way (a starved executor, late messages,
lost joint states). ``tests`` and ``bench/bench_starved_receiver.py`` use them.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from gesture_motion.limits import JointLimitArrays
from motion_planner.executed_motion import ExecutedMotion
from motion_planner.joint_map import JointMap
from motion_planner.node_parameters import PARAMETERS, stream_session
from motion_planner.segment_library import SegmentLibrary
from motion_planner.stream_session import StreamSession
from motion_planner.trajectory_stream import Chunk


@dataclass(frozen=True)
class Accepted:
    """A message the receiver accepted, first run at ``time``: its first command's step from the command
    before it, as a multiple of one period's motion at the velocity limit (the largest over the joints)."""

    time: float
    step_periods: float


class StockJtc:
    """A stock JTC's command, one control period at a time (module docstring)."""

    def __init__(self, positions: np.ndarray, limits: JointLimitArrays, period_s: float, depth: int = 10) -> None:
        self.limits = limits
        self.period_s = float(period_s)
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
        """Every queued message, in order: dropped when it ended before ``now``, else it is the trajectory."""
        while self._queue:
            chunk = self._queue.popleft()
            if chunk.times[-1] < now - 1e-9:
                self.rejected += 1
                continue
            self._trajectory = (now, chunk.times, chunk.positions, self.command.copy())
            self._pending = True

    def control(self, t: float) -> None:
        """The control period at ``t``: the command, its velocity (backward difference), the record."""
        previous = self.command
        if self._trajectory is not None:
            accepted, times, positions, before = self._trajectory
            if t < times[0]:  # the first point is not due yet: toward it from the command JTC had
                self.command = before + (positions[0] - before) * (t - accepted) / (times[0] - accepted)
            else:
                self.command = np.array([np.interp(t, times, positions[:, j]) for j in range(positions.shape[1])])
        if self._pending:
            step = np.abs(self.command - previous) / (self.limits.velocity * self.period_s)
            self.accepted.append(Accepted(t, float(step.max())))
            self._pending = False
        self.velocity = (self.command - previous) / self.period_s
        self.times.append(t)
        self.positions.append(self.command.copy())

    def motion(self) -> ExecutedMotion:
        """The executed motion so far (what its joint states say)."""
        return ExecutedMotion(np.array(self.times), np.array(self.positions), self.limits.velocity,
                              self.limits.acceleration)


def planner_session(library: SegmentLibrary, joint_map: JointMap, **parameters: object) -> StreamSession:
    """The planner node's session in real time with its default parameters (``parameters`` override them),
    started at 0 from the joint map's rest pose, the e-stop released."""
    session = stream_session({**PARAMETERS.defaults(), **parameters}, library, joint_map, False,
                             lambda kind, text, now: None)
    session.observe_start_pose(joint_map.joint_names, joint_map.rest_pose.tolist())
    session.supervisor.on_estop(False, 0.0)  # the operator's release, heard at once
    session.start(0.0, 0)
    return session


def _never(_t: float) -> bool:
    return False


@dataclass
class ReceiverRun:
    """The planner session against a :class:`StockJtc`, one period at a time: the receiver's control period,
    its joint state to the planner (unless starved or lost), a horizon every ``horizon_every`` periods, the
    planner's tick and its message, delivered at once (unless late)."""

    session: StreamSession
    receiver: StockJtc
    horizon_means: np.ndarray
    horizon_every: int = 20
    #: per closed-loop re-plan: (time, the first point of the message after it, the receiver's command then)
    restarts: list[tuple[float, np.ndarray, np.ndarray]] = field(default_factory=list)

    def run(self, start: float, end: float, starved: Callable[[float], bool] = _never,
            late: Callable[[float], bool] = _never, unheard: Callable[[float], bool] = _never) -> None:
        """Periods from ``start`` to ``end``: ``starved(t)``, the receiver's executor does not run at t;
        ``late(t)``, the message sent at t reaches it after its end (dropped); ``unheard(t)``, the joint state
        of t is lost on its way to the planner."""
        session, receiver, dt = self.session, self.receiver, self.receiver.period_s
        stddevs = np.full_like(self.horizon_means, 0.1)
        for k in range(round(start / dt), round(end / dt)):
            t = round(k * dt, 9)
            if receiver.starved and not starved(t):
                receiver.starved = False
                receiver.process(t)
            receiver.starved = starved(t)
            receiver.control(t)
            if not (receiver.starved or unheard(t)):
                session.closed_loop.measure(t, receiver.command, receiver.velocity)
            if k % self.horizon_every == 0:
                session.on_horizon(self.horizon_means, stddevs, t, 1 / 3, t)
            replans = session.closed_loop.replans
            chunk = session.tick(t)
            session.after_send(t)
            if chunk is None:
                continue
            if session.closed_loop.replans > replans:
                self.restarts.append((t, chunk.positions[0].copy(), receiver.command.copy()))
            if late(t):
                receiver.rejected += 1
            else:
                receiver.deliver(chunk, t)
