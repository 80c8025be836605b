"""What the planner node streams, ROS-free: horizon checks, the safe point stream, and a trajectory merger.

* :func:`validate_horizon` -- a received horizon (the MotionHorizon fields as numbers) is accepted or
  rejected with a :class:`HorizonRejected` naming the message field (``mean``, ``stddev``,
  ``step_period``, ``first_step_stamp``); the node logs it, throttled by :class:`ThrottledWarnings`.
* :class:`SafeStream` -- the points the node sends each stream period: the report's animation
  (:class:`motion_planner.planner.AnimationStream`, chapter 7) while the
  :class:`motion_planner.watchdog.SafetySupervisor` says ``RUNNING``; its stop ramp (every joint to
  zero velocity at its acceleration limit) in HOLD / ESTOP / RELEASED; from that standstill, the
  stream's rest behaviour (toward the rest pose, each joint at ``rest_speed_rad_s``) in REST. EVERY
  chunk is checked with :func:`gesture_motion.limits.check_trajectory` against the URDF position,
  velocity and acceleration limits, continuing from the last point already sent (velocities and
  accelerations are finite differences across chunks); a point that fails is never returned.
  Every chunk ends with a braking tail (:func:`braking_tail`): if no further chunk comes, the receiver
  decelerates to rest at the acceleration limits instead of stopping dead, and a stock
  joint_trajectory_controller (whose default forbids a non-zero end velocity) accepts it. The stream
  knows what the receiver executes (:attr:`SafeStream.receiver`): after a stall it restarts from the
  tail's state, and the node's closed loop compares measured joint states with it
  (:meth:`SafeStream.deviation`) and re-plans from the measured state (:meth:`SafeStream.restart_from`), and
  holds while they are silent (:meth:`SafeStream.hold_for_silent_receiver`).
* :class:`ExecutedTrajectory` -- the point sequence a receiver with *replace-the-future* semantics
  executes from a series of chunks (the simulator, joint_trajectory_controller); used by the safety
  check above and by tests that verify what was received.

Times are seconds on one clock (the node uses ROS time minus its start time).
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from gesture_motion.limits import JointLimitArrays, braking_speed, check_trajectory
from gesture_ros.throttle import ThrottledWarnings  # noqa: F401 (re-exported: the planner node's import)
from motion_planner.planner import AnimationStream
from motion_planner.segment_library import PARAMETER_NAMES
from motion_planner.watchdog import SafetyMode


# ---- horizons --------------------------------------------------------------------------------------
class HorizonRejected(ValueError):
    """A horizon that must not be used; ``field`` names the MotionHorizon field at fault, ``problem`` the
    kind of fault (``key``, both together, is what the node throttles warnings by: an empty horizon and
    a NaN one are different problems and each gets its own warning)."""

    def __init__(self, field: str, reason: str, problem: str = "invalid") -> None:
        super().__init__(f"horizon.{field}: {reason}")
        self.field = field
        self.problem = problem

    @property
    def key(self) -> str:
        return f"{self.field}.{self.problem}"


@dataclass(frozen=True)
class HorizonLimits:
    """How far a horizon's stamps may lie from now: its end may be at most ``max_age_s`` in the past,
    its first step at most ``max_lead_s`` in the future."""

    max_age_s: float = 2.0
    max_lead_s: float = 2.0


def check_parameter_reading(horizon_reading: str, library_reading: str) -> None:
    """:class:`HorizonRejected` when the horizon and the motion library state different section-3.3 readings.

    The two readings of the report's parameters (``magnitude``, ``printed``) give different numbers for
    the same motion: selecting segments of one by predictions of the other would be silently wrong.
    Either side not stating its reading (empty) is accepted.
    """
    if horizon_reading and library_reading and horizon_reading != library_reading:
        raise HorizonRejected(
            "parameter_reading",
            f"the horizon's parameters follow the {horizon_reading!r} reading of section 3.3, the motion "
            f"library's the {library_reading!r} reading (use a model trained with --reading {library_reading}, "
            f"or a library built with reading {horizon_reading!r})", "mismatch")


def validate_horizon(means: np.ndarray, stddevs: np.ndarray, first_step_time: float, step_period: float,
                     now: float, limits: HorizonLimits = HorizonLimits()) -> tuple[np.ndarray, np.ndarray]:
    """(means, stddevs) as float (H, 5) arrays in :data:`PARAMETER_NAMES` order, or :class:`HorizonRejected`."""
    dims = len(PARAMETER_NAMES)
    mean = np.asarray(means, dtype=float)
    stddev = np.asarray(stddevs, dtype=float)
    if mean.size == 0:
        raise HorizonRejected("mean", "empty (no predicted steps)", "empty")
    if mean.ndim != 2 or mean.shape[1] != dims:
        raise HorizonRejected("mean", f"expected (steps, {dims}) values, got shape {mean.shape}", "shape")
    if stddev.shape != mean.shape:
        got = stddev.shape[0] if stddev.ndim else 0
        raise HorizonRejected("stddev", f"expected {mean.shape[0]} steps like mean, got {got}", "shape")
    finite = np.isfinite(mean)
    if not finite.all():  # where: only then (argwhere costs more than the whole check of a good horizon)
        k, d = (int(i) for i in np.argwhere(~finite)[0])
        raise HorizonRejected("mean", f"step {k} {PARAMETER_NAMES[d]} is {mean[k, d]}", "not_finite")
    valid = np.isfinite(stddev) & (stddev >= 0)
    if not valid.all():
        k, d = (int(i) for i in np.argwhere(~valid)[0])
        raise HorizonRejected("stddev", f"step {k} {PARAMETER_NAMES[d]} is {stddev[k, d]} (must be finite, >= 0)",
                              "not_finite")
    if not (math.isfinite(step_period) and step_period > 0):
        raise HorizonRejected("step_period", f"must be a positive duration, got {step_period} s", "not_positive")
    if not math.isfinite(first_step_time):
        raise HorizonRejected("first_step_stamp", f"is {first_step_time}", "not_finite")
    end = first_step_time + mean.shape[0] * step_period
    if end < now - limits.max_age_s:
        raise HorizonRejected("first_step_stamp", f"horizon ended {now - end:.3f} s ago (more than "
                                                  f"{limits.max_age_s:g} s): stamp on another clock?", "stale")
    if first_step_time > now + limits.max_lead_s:
        raise HorizonRejected("first_step_stamp", f"first step {first_step_time - now:.3f} s in the future "
                                                  f"(more than {limits.max_lead_s:g} s): stamp on another clock?",
                              "future")
    return mean, stddev


# ---- what a receiver executes -----------------------------------------------------------------------
class ExecutedTrajectory:
    """Points (t, q) as executed under replace-the-future semantics: a chunk starting at ``t0`` drops
    every earlier-merged point at or after ``t0``. Keeps the last ``keep_s`` seconds (all if None)."""

    def __init__(self, keep_s: float | None = None) -> None:
        self.keep_s = keep_s
        self._times: deque[float] = deque()
        self._positions: deque[np.ndarray] = deque()

    def __len__(self) -> int:
        return len(self._times)

    def before(self, t: float) -> tuple[float, np.ndarray] | None:
        """The last merged point strictly before ``t`` (None if there is none)."""
        for time_s, q in zip(reversed(self._times), reversed(self._positions), strict=True):
            if time_s < t - 1e-9:
                return time_s, q
        return None

    def merge(self, times: np.ndarray, positions: np.ndarray) -> None:
        if len(times) == 0:
            return
        while self._times and self._times[-1] >= times[0] - 1e-9:
            self._times.pop()
            self._positions.pop()
        self._times.extend(float(t) for t in times)
        self._positions.extend(np.asarray(positions, dtype=float))
        if self.keep_s is not None:
            while len(self._times) > 2 and self._times[0] < self._times[-1] - self.keep_s:
                self._times.popleft()
                self._positions.popleft()

    def arrays(self) -> tuple[np.ndarray, np.ndarray]:
        return np.array(self._times), np.array(self._positions)

    def forget_before(self, t: float) -> None:
        """Drop the points before ``t`` except the last of them (the receiver holds it until the next)."""
        while len(self._times) > 1 and self._times[1] <= t:
            self._times.popleft()
            self._positions.popleft()

    def window(self, start: float, end: float) -> tuple[np.ndarray, np.ndarray]:
        """The merged points with ``start <= t <= end``, plus the last one before ``start`` (the receiver
        holds it until the next): what the receiver was commanded over that window."""
        times = np.fromiter(self._times, float, len(self._times))
        first = max(int(np.searchsorted(times, start - 1e-9)) - 1, 0)
        last = max(int(np.searchsorted(times, end + 1e-9)), first + 1)  # a window before the first point: it
        return times[first:last], np.array([self._positions[k] for k in range(first, last)])


class ClockRate:
    """Sim seconds per wall second of a ``/clock``, from successive (wall, sim) readings: a peak hold that
    rises to a faster reading at once and decays by ``decay`` per reading otherwise.

    The node scales its look-ahead by it under ``use_sim_time``: ``lookahead_s`` is a wall-clock margin
    (how long the node may be late before the receiver runs out of points), which is
    ``lookahead_s * rate`` seconds of sim time. Rising at once: a look-ahead shorter than the clock's next
    step is a stall. Never below 1 (a slow or paused clock keeps the plain look-ahead). A reading faster
    than ``max_rate`` is a clock jump (a replay starting, a seek), not a rate: it is ignored. Readings are
    taken over at least ``window_s`` of wall time: /clock messages queued while the node was busy arrive
    in a burst, which over one short tick would look like a much faster clock. The first reading needs no
    window (the node is idle then, and the stream's first look-ahead depends on it)."""

    def __init__(self, decay: float = 0.98, max_rate: float = 100.0, window_s: float = 0.05) -> None:
        if not 0.0 <= decay <= 1.0:
            raise ValueError(f"decay must be in [0, 1], got {decay}")
        self.decay = decay
        self.max_rate = max_rate
        self.window_s = window_s
        self.rate = 1.0
        self.measured = False
        self._last: tuple[float, float] | None = None

    def update(self, wall_s: float, sim_s: float) -> float:
        if self._last is None or sim_s < self._last[1]:
            self._last = (wall_s, sim_s)  # the first reading, or the clock went back: start again
            return self.rate
        if wall_s - self._last[0] < (self.window_s if self.measured else 1e-6):
            return self.rate
        measured = (sim_s - self._last[1]) / (wall_s - self._last[0])
        if measured <= self.max_rate:
            self.rate = max(1.0, measured, self.rate * self.decay)
            self.measured = True
        self._last = (wall_s, sim_s)
        return self.rate


# ---- the safe stream ------------------------------------------------------------------------------
#: how long the stream keeps the chunks it sent (by first point), for a receiver whose joint states went
#: silent up to this long ago (the planner node's hold comes joint_states_timeout_s, at most lookahead_s, after it)
CHUNK_HISTORY_S = 2.0


@dataclass(frozen=True)
class Chunk:
    """Points to send: times (n,), positions and velocities (n, J). ``mode`` produced them.

    The first ``planned`` points are the plan; the rest is the braking tail (:func:`braking_tail`): what
    the receiver executes if no further message comes, ending at rest (last velocities exactly zero).
    """

    times: np.ndarray
    positions: np.ndarray
    velocities: np.ndarray
    mode: SafetyMode
    planned: int

    @property
    def planned_until(self) -> float:
        """Time of the last planned (not tail) point."""
        return float(self.times[self.planned - 1])


def _interpolate(times: np.ndarray, positions: np.ndarray, t: float) -> np.ndarray:
    """Positions (n, J) at times (n,) linearly interpolated at ``t``, held before the first and after the last."""
    return np.array([np.interp(t, times, positions[:, j]) for j in range(positions.shape[1])])


def braking_tail(time: float, positions: np.ndarray, velocities: np.ndarray, limits: JointLimitArrays,
                 dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Points ``dt`` apart after the state (``time``, ``positions``, ``velocities``) that bring every joint
    to rest at its acceleration limit: ``|v_k| = max(|v_0| - k a_max dt, 0)``, ``q_k = q_{k-1} + v_k dt``.

    Velocities are backward differences, like the stream's, so the tail continues a checked stream within
    the acceleration limit; the last point has velocity exactly 0 for every joint (as a stock
    joint_trajectory_controller requires of a trajectory's end). A stream planned by the limits filter can
    always stop before a position limit at ``a_max`` (its braking bound), so the positions stay inside
    them; they are clamped against rounding. Empty arrays when the state is at rest.
    """
    speed = np.minimum(np.abs(velocities), limits.velocity)
    steps = int(np.ceil(speed / (limits.acceleration * dt) - 1e-9).max()) if speed.size else 0
    if steps <= 0:
        return np.zeros(0), np.zeros((0, len(positions))), np.zeros((0, len(positions)))
    k = np.arange(1, steps + 1)[:, None]
    tail_v = np.sign(velocities) * np.maximum(speed - k * limits.acceleration * dt, 0.0)
    # np.minimum/np.maximum: np.clip's floats without its Python wrapper (these run on every chunk)
    tail_q = np.minimum(np.maximum(positions + np.cumsum(tail_v * dt, axis=0), limits.lower), limits.upper)
    tail_v[-1] = 0.0
    return time + dt * k[:, 0], tail_q, tail_v


class SafeStream:
    """The node's stream (see the module docstring).

    ``make_stream(start_time, positions)`` builds the :class:`AnimationStream` starting at rest at
    ``positions`` (once, at construction); after a stall :meth:`recover_if_stalled` restarts that same
    stream (:meth:`AnimationStream.restart`, no rebuild). REST uses the stream's own rest behaviour
    (:meth:`AnimationStream.rest`: every joint toward the rest pose at ``rest_speed_rad_s`` per joint,
    default the config's ``idle_speed_rad_s``, through the limits filter), entered from the standstill
    of the stop ramp; leaving it is :meth:`AnimationStream.resume`. ``points_per_chunk`` points
    ``point_period`` apart per call.
    """

    def __init__(self, make_stream: Callable[[float, np.ndarray], AnimationStream], limits: JointLimitArrays,
                 point_period: float, points_per_chunk: int, start_time: float,
                 initial_positions: np.ndarray, rest_speed_rad_s: float | None = None) -> None:
        if points_per_chunk < 1:
            raise ValueError(f"points_per_chunk must be >= 1, got {points_per_chunk}")
        if rest_speed_rad_s is not None and not (math.isfinite(rest_speed_rad_s) and rest_speed_rad_s > 0):
            raise ValueError(f"rest_speed_rad_s must be a positive number, got {rest_speed_rad_s}")
        self.make_stream = make_stream
        self.limits = limits
        self.point_period = float(point_period)
        self.points_per_chunk = int(points_per_chunk)
        self.rest_speed_rad_s = rest_speed_rad_s
        q0 = np.clip(np.asarray(initial_positions, dtype=float), limits.lower, limits.upper)
        self.stream = make_stream(start_time, q0)
        self._braking_limits = self.stream.limits  # the planning limits (velocity/acceleration scales applied)
        self._frontier = start_time
        self.mode = SafetyMode.RUNNING
        self._requested_mode = SafetyMode.RUNNING  # the supervisor's, before a silent receiver's hold
        # verified points (time, positions, velocities) in time order, the start state first: the ones
        # sent and the next period's, checked ahead (see prepare)
        self._chain: deque[tuple[float, np.ndarray, np.ndarray]] = deque(maxlen=512)
        self._chain.append((start_time, q0, np.zeros_like(q0)))
        self._last_sent_time = start_time
        # the last planned point the receiver has (an onset's re-plan replaces points before it: no stall)
        self._sent_until = start_time
        # what the receiver executes (replace-the-future merge of every chunk sent, braking tails included)
        self.receiver = ExecutedTrajectory()
        self.receiver.merge(np.array([start_time]), q0[None, :])
        # sim-time streaming (catch_up_chunk): the plan changed at this time (stop, resume, rest,
        # restart), so the next chunk must replace the future from here rather than append
        self._replan_at: float | None = None
        # the chunks sent in the last CHUNK_HISTORY_S (by first point): what a receiver that stopped hearing the
        # planner at some time executes is the last of them sent by then (receiver_state_as_of)
        self._sent: deque[Chunk] = deque()
        #: the receiver's joint states went silent: the stream holds (hold_for_silent_receiver) until they return
        self.receiver_silent = False
        self.rejected_points = 0
        self.stalls = 0
        self.chunks_sent = 0
        self.last_problems: list[str] = []

    # ---- inputs ------------------------------------------------------------------------------------
    def update_horizon(self, means: np.ndarray, stddevs: np.ndarray, first_step_time: float,
                       step_period: float, in_silence: bool = False) -> None:
        """The latest horizon (used from the next segment selection on; ignored while resting);
        ``in_silence``: the speaker is silent (:meth:`AnimationStream.update_horizon`)."""
        self.stream.update_horizon(means, stddevs, first_step_time, step_period, in_silence)

    def emphasis_onset(self, now: float) -> bool:
        """A loud syllable begins at ``now``: the look-ahead already sent is planned again from the receiver's
        state at the last grid time at or before ``now`` (:meth:`AnimationStream.emphasis_onset`), so the stroke
        comes ``stroke_rise_s`` after the onset rather than after the look-ahead; the next chunk replaces the
        future from there, as after a closed-loop re-plan, and passes the same limits check. Before the first
        chunk the stroke is planned from the next point. False: ignored (not running, or the stream ignores it)."""
        if self.chunks_sent == 0:
            return self.stream.emphasis_onset()
        if self.mode is not SafetyMode.RUNNING:
            return False
        restart = self.grid_time(now)
        q, v = self._clipped(*self.receiver_state(restart))
        if not self.stream.emphasis_onset(restart, q, v):
            return False
        self._replace_from(restart, q, v)
        return True

    def set_mode(self, mode: SafetyMode, now: float) -> None:
        """Apply a supervisor mode from ``now`` on (idempotent when the mode does not change). While the
        receiver is silent, RUNNING and REST hold instead (no new motion for a receiver that may not run)."""
        self._requested_mode = mode
        if self.receiver_silent and mode in (SafetyMode.RUNNING, SafetyMode.REST):
            mode = SafetyMode.HOLD
        previous, self.mode = self.mode, mode
        if mode is previous:
            return
        self._replan_at = now
        if mode is SafetyMode.RUNNING:
            self.stream.resume(now)
        elif mode is SafetyMode.REST:
            if not self.stream.stopping:
                self.stream.stop(now)  # rest starts from zero velocity (see _maybe_rest)
        elif self.stream.resting or not self.stream.stopping:
            self.stream.stop(now)  # HOLD, ESTOP, RELEASED: every joint to zero velocity at its acceleration limit

    def _maybe_rest(self, now: float) -> None:
        if self.mode is SafetyMode.REST and not self.stream.resting and self.stream.stopped:
            # held at zero velocity: from here the stream's rest behaviour takes the robot to the rest pose
            self.stream.rest(now, self.rest_speed_rad_s)
            self._replan_at = now

    @property
    def planned_until(self) -> float:
        """Time of the last point planned so far (a new horizon can only change points after it)."""
        return self._frontier

    # ---- producing points --------------------------------------------------------------------------
    def stalled(self, now: float) -> bool:
        """The next point due (the first at or after ``now``) would not follow the last point sent by one
        period: the caller missed the look-ahead (or started late) and the receiver has run into the last
        chunk's braking tail. Never before the first chunk: a stream started in the past (sim time) catches
        up, nobody executes anything yet."""
        return self.chunks_sent > 0 and self._sent_until < now - self.point_period - 1e-9

    def recover_if_stalled(self, now: float) -> bool:
        """After a stall the receiver has followed the last chunk's braking tail (and holds its end): the
        stream restarts from the state the tail has at the last grid time before ``now`` -- moving or at
        rest -- instead of jumping to where its plan went on meanwhile. Returns whether it restarted."""
        if not self.stalled(now):
            return False
        restart = self.grid_time(now)
        q, v = self.receiver_state(restart)
        self.restart_from(restart, q, v)
        self.stalls += 1
        return True

    def grid_time(self, t: float) -> float:
        """The last time at or before ``t`` on the grid of the points sent (``point_period`` apart): a
        restart there keeps one point per period across the splice, as receivers that resample expect."""
        periods = math.floor((t - self._last_sent_time) / self.point_period + 1e-9)
        return self._last_sent_time + periods * self.point_period

    def receiver_state(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """Position (linear between points) and velocity (backward difference over ``point_period``) the
        receiver is commanded at ``t`` by what was sent; the last point holds after the end."""
        times, positions = self.receiver.window(t - self.point_period, t)
        return self._state_at(times, positions, t)

    def _state_at(self, times: np.ndarray, positions: np.ndarray, t: float) -> tuple[np.ndarray, np.ndarray]:
        q = _interpolate(times, positions, t)
        return q, (q - _interpolate(times, positions, t - self.point_period)) / self.point_period

    def _last_sent_by(self, t: float) -> Chunk | None:
        """The last chunk sent by ``t`` (its first point at or before it) among those kept."""
        return next((chunk for chunk in reversed(self._sent) if chunk.times[0] <= t + 1e-9), None)

    def receiver_state_as_of(self, heard_at: float, t: float) -> tuple[np.ndarray, np.ndarray]:
        """The state (as :meth:`receiver_state`) at ``t`` of a receiver that has received nothing since
        ``heard_at``: the last chunk sent by then replaced the future and, no message following, it runs
        that chunk's plan, its braking tail, and holds its end."""
        last = self._last_sent_by(heard_at)
        if last is None:
            return self.receiver_state(t)  # sent before the history kept: long ended, all receivers hold alike
        before_times, before_positions = self.receiver.window(last.times[0] - 2 * self.point_period,
                                                              last.times[0])
        earlier = before_times < last.times[0] - 1e-9
        times = np.concatenate([before_times[earlier], last.times])
        return self._state_at(times, np.vstack([before_positions[earlier], last.positions]), t)

    def hold_keeps_to_plan(self, now: float, heard_at: float) -> bool:
        """Whether a hold at ``now`` (:meth:`hold_for_silent_receiver`) is the same motion for a receiver that
        heard nothing since ``heard_at`` and one that heard everything: the plan of the last message sent by
        then has not ended."""
        last = self._last_sent_by(heard_at)
        return last is not None and last.planned_until >= now - 1e-9

    def hold_for_silent_receiver(self, now: float, heard_at: float) -> None:
        """The receiver's joint states are silent since ``heard_at``: it may have run no message sent since
        (a starved executor; its control loop goes on with the last one it accepted), or every one (only its
        joint states were lost). The stream stops planning motion and holds (:meth:`set_mode` keeps RUNNING
        and REST from moving until :meth:`resume_heard_receiver`), so that whatever message such a receiver
        accepts later commands what it is doing, not where the plan went meanwhile:

        - held by the end of the plan of the last message sent by ``heard_at`` (the node's timeout is
          shorter than its look-ahead): the plan runs to that point and brakes from there, as that
          message's braking tail does -- the same motion for both receivers;
        - later (a check that came late; the closed loop holds then only if the planner itself ran on
          time): the stream continues from the state of a receiver that heard nothing since ``heard_at``
          (braking on that tail) at the grid time before ``now``."""
        self.receiver_silent = True
        moving = self.mode in (SafetyMode.RUNNING, SafetyMode.REST)
        if not moving:
            return  # already stopping (e-stop, watchdog): no new motion is planned
        self.mode = SafetyMode.HOLD
        self._replan_at = now
        last = self._last_sent_by(heard_at)
        if last is None:
            self.stream.stop(now)
        elif self.hold_keeps_to_plan(now, heard_at):
            self.stream.stop(last.planned_until + 0.5 * self.point_period)  # its points up to there stay
        else:
            restart = self.grid_time(now)
            q, v = self.receiver_state_as_of(heard_at, restart)
            self.restart_from(restart, q, v)  # not RUNNING: the stream stops from that state

    def resume_heard_receiver(self, now: float, heard_at: float, positions: np.ndarray,
                              velocities: np.ndarray, from_measured: bool = True) -> None:
        """Joint states are back (the measured ``positions``, ``velocities`` at ``heard_at``): the supervisor's
        mode applies again. ``from_measured`` (the arm is off the hold's plan): the stream restarts from the
        measured state, extrapolated to the grid time before ``now``; else it goes on from its own plan, the
        motion resuming after the point due now (sent already: it stays as the receiver has it)."""
        self.receiver_silent = False
        if self._requested_mode in (SafetyMode.RUNNING, SafetyMode.REST):
            self.mode = self._requested_mode
        if from_measured:
            restart = self.grid_time(now)
            q = np.asarray(positions, dtype=float)
            v = np.asarray(velocities, dtype=float)
            self.restart_from(restart, q + v * (restart - heard_at), v)  # RUNNING plays from it, others stop
        elif self.mode is SafetyMode.RUNNING:
            resume = self.grid_time(now) + self.point_period
            self.stream.resume(resume)
            self._replan_at = resume

    def deviation(self, t: float, measured: np.ndarray, lag_s: float) -> tuple[float, int]:
        """How far measured positions at ``t`` are from what the receiver was commanded: the smallest, over
        commanded poses in ``[t - lag_s, t]`` (a servo lags its setpoint), of the largest joint difference;
        and the joint of that largest difference."""
        times, positions = self.receiver.window(t - lag_s, t)
        inside = times >= t - lag_s - 1e-9
        candidates = np.vstack([positions[inside] if inside.any() else positions[-1:],
                                _interpolate(times, positions, t)[None, :]])
        per_pose = np.abs(candidates - np.asarray(measured, dtype=float)[None, :])
        best = int(np.argmin(per_pose.max(axis=1)))
        return float(per_pose[best].max()), int(np.argmax(per_pose[best]))

    def restart_from(self, time: float, positions: np.ndarray, velocities: np.ndarray) -> None:
        """Forget the plan and continue from the state (``positions``, ``velocities``) at ``time``: the next
        point is ``point_period`` later and every point after it is planned from this state within the
        limits (the current mode applies: a stopped stream ramps down from it). Used after a stall (the
        state the braking tail reached) and by the closed loop (the measured state)."""
        q, v = self._clipped(positions, velocities)
        self.stream.restart(time, q, v)
        if self.mode is not SafetyMode.RUNNING:
            self.stream.stop(time)
        self._replace_from(time, q, v)
        self._sent_until = time

    def _clipped(self, positions: np.ndarray, velocities: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """A restart state within the limits: positions inside them, and no joint faster toward a position limit
        than it can still brake from at the planning limits (a measured state, extrapolated to the restart,
        can be: its first planned point would then stop at the limit beyond the acceleration limit, and the
        limits check withhold it and every point after it)."""
        q = np.clip(np.asarray(positions, dtype=float), self.limits.lower, self.limits.upper)
        v = np.clip(np.asarray(velocities, dtype=float), -self.limits.velocity, self.limits.velocity)
        plan = self._braking_limits
        reach = plan.acceleration * self.point_period  # one step's change of speed
        return q, np.clip(v, -(braking_speed(q - plan.lower, plan.acceleration, self.point_period) + reach),
                          braking_speed(plan.upper - q, plan.acceleration, self.point_period) + reach)

    def _replace_from(self, time: float, q: np.ndarray, v: np.ndarray) -> None:
        """The stream was re-planned from the state (``q``, ``v``) at ``time``: the verified points after it
        are forgotten and the next chunk replaces the future from ``time + point_period``."""
        chain = self._chain
        while len(chain) > 1 and (chain[-1][0] > self._last_sent_time + 1e-9 or chain[-1][0] >= time - 1e-9):
            chain.pop()  # verified ahead but never sent, or replaced from here on
        self._frontier = time
        chain.append((time, q, v))
        self._last_sent_time = time
        self._replan_at = time + self.point_period

    def next_chunk(self, now: float) -> Chunk | None:
        """The verified points at or after ``now`` (None when no point passes the limits check)."""
        if self.chunks_sent == 0 and self._last_sent_time < now - self.point_period - 1e-9:
            # the first call came late (a slow start-up): nothing was sent, so the receiver is still at the
            # start positions; the animation starts from them now, not from where its plan went meanwhile
            # (whose first point would be more than one period's motion away: every point rejected)
            _, q0, v0 = self._chain[0]
            self.restart_from(now - self.point_period, q0, v0)
        self._maybe_rest(now)
        times, positions, velocities = self.stream.next_points(now, self.points_per_chunk)
        self._frontier = max(self._frontier, float(times[-1]))
        keep = self._extend_chain(times, positions, velocities, count=True)
        if keep == 0:
            return None
        self._replan_at = None
        return self._send(times, positions, velocities, 0, keep)

    def _send(self, times: np.ndarray, positions: np.ndarray, velocities: np.ndarray, first: int,
              keep: int) -> Chunk:
        """Points ``first:keep`` as a chunk with its braking tail; what the receiver will execute is updated."""
        self._last_sent_time = self._sent_until = float(times[keep - 1])
        self.chunks_sent += 1
        # v = (q_k - q_{k-1}) / dt can exceed the limit by a rounding error: keep receivers from clamping
        sent_velocities = np.minimum(np.maximum(velocities[first:keep], -self.limits.velocity), self.limits.velocity)
        # at the planning limits (the URDF's x acceleration_scale): the margin that keeps the executed
        # deceleration within the URDF limit after the servo's overshoot
        tail_t, tail_q, tail_v = braking_tail(self._last_sent_time, positions[keep - 1], velocities[keep - 1],
                                              self._braking_limits, self.point_period)
        chunk = Chunk(np.concatenate([times[first:keep], tail_t]), np.concatenate([positions[first:keep], tail_q]),
                      np.concatenate([sent_velocities, tail_v]), self.mode, keep - first)
        # the closed loop and the stall restart look back at most a look-ahead; keep a second (a sim-time
        # chunk can reach 4 s ahead, so trimming from the end would lose "now")
        self.receiver.forget_before(float(chunk.times[0]) - 1.0)
        self.receiver.merge(chunk.times, chunk.positions)
        self._sent.append(chunk)
        while self._sent[0].times[0] < chunk.times[0] - CHUNK_HISTORY_S:
            self._sent.popleft()
        return chunk

    def catch_up_chunk(self, now: float, lookahead_s: float) -> Chunk | None:
        """Sim-time streaming: every point not sent yet up to ``now + lookahead_s`` (None if none is due).

        Under a fast ``/clock`` one call covers many point periods: the chunk starts right after the last
        point sent -- points the clock has already passed included, so the output keeps one point per
        ``point_period`` of sim time however rarely this is called -- and receivers keep what they have
        (replace-the-future from the chunk's first point changes nothing already sent). After the plan
        changed (a mode change: stop ramp, resume, rest; a stall restart) the chunk starts at the change
        instead and replaces the future from there. Every point passes the same limits check as in
        :meth:`next_chunk`.
        """
        self._maybe_rest(now)
        if self._replan_at is not None:
            start = min(self._replan_at, now)
        else:
            start = self._last_sent_time + self.point_period - 1e-9
        end = now + lookahead_s
        if start > end:
            return None
        # the stream keeps its points from ``now`` on (sent ones included): a stop or rest at ``now``
        # re-plans them, which it could not if they had been dropped up to the last point sent
        first = min(start, now)
        count = math.floor((end - first) / self.point_period + 1e-6) + 1
        # only the points from ``start`` on come back: the ones before it were sent and verified already
        # (the plan only changes them through a mode change or restart, which sets _replan_at)
        times, positions, velocities = self.stream.next_points(first, count, since=start)
        if len(times) == 0:
            return None
        self._frontier = max(self._frontier, float(times[-1]))
        keep = self._extend_chain(times, positions, velocities, count=True)
        fresh = int(np.searchsorted(times[:keep], start - 1e-9))
        if fresh >= keep:
            return None
        self._replan_at = None
        return self._send(times, positions, velocities, fresh, keep)

    def prepare(self, now: float, extra: int = 2) -> None:
        """After a chunk was sent: plan and verify the next period's points now, so the next call (at
        about ``now + point_period``) only looks them up before sending."""
        times, positions, velocities = self.stream.next_points(now, self.points_per_chunk + extra)
        self._frontier = max(self._frontier, float(times[-1]))
        self._extend_chain(times, positions, velocities, count=False)

    # ---- the check on every point ------------------------------------------------------------------
    def _extend_chain(self, times: np.ndarray, positions: np.ndarray, velocities: np.ndarray,
                      count: bool) -> int:
        """How many leading points of a planned run are verified: points already in the chain with the
        same values are; the others are checked with :func:`check_trajectory` against the chain point
        before them (it replaces chain points at and after their time: replace-the-future)."""
        chain = self._chain
        j = len(chain) - 1
        while j > 0 and chain[j][0] > times[0] + 1e-9:
            j -= 1
        known = 0
        if abs(chain[j][0] - times[0]) <= 1e-9:
            # one vectorised comparison of the overlap (it is most of every call: the points of the last
            # prepare are looked up again before they are sent)
            overlap = min(len(times), len(chain) - j)
            entries = [chain[j + k] for k in range(overlap)]
            same = ((np.abs(np.array([e[0] for e in entries]) - times[:overlap]) <= 1e-9)
                    & np.all(np.stack([e[1] for e in entries]) == positions[:overlap], axis=1))
            known = overlap if same.all() else int(np.argmin(same))
            cut = j + known
        else:
            cut = j + 1
        if known == len(times):
            return known
        cut = max(cut, 1)  # the start state stays
        _, q_prev, v_prev = chain[cut - 1]
        rows = np.vstack([q_prev[None, :], positions[known:]])
        problems = check_trajectory(self.limits, rows, self.point_period, v_prev)
        fresh = len(rows) - 1
        if problems:
            # the longest prefix that passes; the rest is never sent
            fresh = 0
            while fresh < len(rows) - 1 and not check_trajectory(self.limits, rows[: fresh + 2], self.point_period,
                                                                 v_prev):
                fresh += 1
            if count:
                self.rejected_points += len(rows) - 1 - fresh
                self.last_problems = problems
        while len(chain) > cut:
            chain.pop()
        for k in range(known, known + fresh):
            chain.append((float(times[k]), positions[k].copy(), velocities[k].copy()))
        return known + fresh
