"""The planner's closed loop: re-plan from the measured joint state when the arm is off the plan, and hold
while the receiver is silent.

The arm is *off* when the measured pose at time t is further than ``tolerance_rad`` (on some joint)
from every pose it was commanded in ``[t - lag_s, t]``: a servo lags its setpoint, so a pose the plan
passed less than ``lag_s`` ago is still on the plan. Then the stream restarts from the measured
position and velocity, on the points' grid (:meth:`SafeStream.grid_time`), at most once per ``lag_s``
(the servo needs that long to answer the new plan). Causes: a late or rejected message, a lagging
controller, a pause, a restart.

The receiver is *silent* when the newest joint state is older than ``silence_timeout_s`` (None: never;
the node sets lookahead_s plus its ``joint_states_timeout_s`` in real time). A receiver whose executor is
starved publishes no joint state and runs no new message, while its control loop goes on with the last
one it accepted; when it runs again it takes the newest queued message that has not ended and jumps to
where that message is at that time -- a stock joint_trajectory_controller does so with no limit. So the
stream stops planning motion: it continues from the state a receiver that heard nothing since its last
joint state is in and holds (:meth:`SafeStream.hold_for_silent_receiver`); fresh joint states restart it
from the measured state (:meth:`SafeStream.resume_heard_receiver`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from motion_planner.trajectory_stream import SafeStream


@dataclass(frozen=True)
class Replan:
    """One re-plan: how far the arm was off (rad) and on which joint (index in the stream's joints)."""

    off_rad: float
    joint: int


@dataclass(frozen=True)
class ReceiverSilence:
    """The receiver's joint states went silent (``resumed`` False: the stream holds; ``silent_s`` the age of
    the newest joint state) or came back (True: re-planned from the measured state; ``silent_s`` the gap
    between the joint states before and after the silence)."""

    silent_s: float
    resumed: bool
    from_measured: bool = False  # resumed off the hold's plan: restarted from the measured state


class ClosedLoop:
    """Keeps the latest measured state; :meth:`update` re-plans ``safe`` from it when the arm is off, and
    holds ``safe`` while the joint states are silent (module docstring)."""

    def __init__(self, tolerance_rad: float, lag_s: float, period_s: float,
                 silence_timeout_s: float | None = None) -> None:
        self.tolerance_rad = float(tolerance_rad)  # 0: off
        self.lag_s = float(lag_s)
        self.period_s = float(period_s)
        self.silence_timeout_s = None if silence_timeout_s is None else float(silence_timeout_s)
        self.measured: tuple[float, np.ndarray, np.ndarray] | None = None  # (stream time, q, v)
        self.replans = 0
        self.stale_checks = 0  # checks skipped: the newest measurement was too old to re-plan from
        self.silent_holds = 0  # holds because the joint states went silent
        self._last_replan = -math.inf
        self._silent_since = -math.inf  # time of the newest joint state when the hold began
        self._last_update = -math.inf
        self._ran_late_at = -math.inf  # the planner's last late check (its own process starved)

    def measure(self, t: float, positions: np.ndarray, velocities: np.ndarray) -> None:
        self.measured = (float(t), np.asarray(positions, dtype=float), np.asarray(velocities, dtype=float))

    def update(self, safe: SafeStream, now: float) -> Replan | ReceiverSilence | None:
        """Re-plan ``safe`` from the measured state if the arm is off the plan, hold it while the joint states
        are silent, restart it when they are back; returns what it did, if anything."""
        # the planner itself ran late (its process starved): the joint states queued meanwhile in its own
        # executor are not in yet, so their age says nothing about the receiver until the next check
        ran_late = now - self._last_update > 2 * self.period_s
        self._last_update = now
        if ran_late:
            self._ran_late_at = now
        if self.tolerance_rad <= 0 or self.measured is None:
            return None
        t, q, v = self.measured
        fresh = now - max(self.lag_s, 2 * self.period_s) <= t <= now + 1e-9
        if safe.receiver_silent:
            if t <= self._silent_since + 1e-9 or (self.silence_timeout_s is not None
                                                  and now - t > self.silence_timeout_s):
                return None  # no joint state since the hold began, or an old one delivered late
            off, _ = safe.deviation(t, q, self.lag_s)
            # on the hold's plan (the receiver ran it, or the tail it had: the same motion): it goes on from
            # there; off it: from the measured state (restarting on the plan's pose keeps the servo's lag out)
            from_measured = off > self.tolerance_rad
            safe.resume_heard_receiver(now, t, q, v, from_measured=from_measured)
            self._last_replan = now
            if from_measured:
                self.replans += 1
            return ReceiverSilence(t - self._silent_since, resumed=True, from_measured=from_measured)
        # past the plan a silent receiver still runs, holding means choosing between a receiver that heard
        # nothing (its tail) and one that heard everything (the plan): after a late tick of the planner's own
        # since the newest joint state the silence is most likely its own, and it does not hold
        own_silence = self._ran_late_at >= t and not safe.hold_keeps_to_plan(now, t)
        if self.silence_timeout_s is not None and now - t > self.silence_timeout_s and not ran_late and not own_silence:
            safe.hold_for_silent_receiver(now, t)
            self._silent_since = t
            self.silent_holds += 1
            return ReceiverSilence(now - t, resumed=False)
        if now - self._last_replan < max(self.lag_s, self.period_s):
            return None
        if not fresh:
            self.stale_checks += 1
            return None  # no fresh measurement to re-plan from (a silent receiver is held above)
        off, joint = safe.deviation(t, q, self.lag_s)
        if off <= self.tolerance_rad:
            return None
        restart = safe.grid_time(now)
        safe.restart_from(restart, q + v * (restart - t), v)
        self._last_replan = now
        self.replans += 1
        return Replan(off, joint)
