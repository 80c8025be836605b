"""Watchdog and e-stop state machine of the planner node (issue 6, "Streaming and safety"), ROS-free.

The report's planner (Levine 2009, chapter 7) assumes a prediction is always there; a robot must also
behave when it is not. :class:`SafetySupervisor` turns three inputs -- horizon arrivals, e-stop
messages and the passing of time (an injected clock: every method takes ``now`` in seconds) -- into
the motion mode the stream must produce:

* ``RUNNING``  -- play the planned animation (gestures while horizons arrive, the planner's idle
  behaviour before the first one: the watchdog is armed by the first horizon);
* ``HOLD``     -- no horizon for longer than ``timeout_s``: decelerate to zero velocity within the
  acceleration limit and hold the pose;
* ``REST``     -- still none ``hold_s`` after the hold began: ramp to the rest pose (within the limits,
  at a low speed) and stay there;
* ``ESTOP``    -- an e-stop is active: decelerate at the acceleration limit to zero velocity, hold;
* ``RELEASED`` -- the e-stop was released but no horizon has arrived since: keep holding. Motion
  resumes only after the release *and* a fresh horizon; without one it ramps to rest ``hold_s``
  after the release, as from HOLD.

A horizon arriving in HOLD or REST resumes motion (``RUNNING``); the stream restarts from where the
robot is, so the resume is smooth. The e-stop wins over everything.
"""

from __future__ import annotations

import enum
import math


class SafetyMode(enum.Enum):
    RUNNING = "running"
    HOLD = "hold"
    REST = "rest"
    ESTOP = "estop"
    RELEASED = "released"

    @property
    def moving(self) -> bool:
        """True when the animation plays (every other mode stops or rests the robot)."""
        return self is SafetyMode.RUNNING


class SafetySupervisor:
    """Watchdog + e-stop latch (see the module docstring). Times are seconds on the caller's clock."""

    def __init__(self, timeout_s: float, hold_s: float) -> None:
        for name, value in (("timeout_s", timeout_s), ("hold_s", hold_s)):
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"watchdog {name} must be a positive number of seconds, got {value}")
        self.timeout_s = float(timeout_s)
        self.hold_s = float(hold_s)
        self.mode = SafetyMode.RUNNING
        self._last_horizon: float | None = None
        self._estop = False
        self._released_at: float | None = None
        self._hold_since: float | None = None

    # ---- inputs ------------------------------------------------------------------------------------
    def on_horizon(self, now: float) -> None:
        """A valid horizon arrived at ``now``."""
        self._last_horizon = now
        self.update(now)

    def on_estop(self, active: bool, now: float) -> None:
        """An e-stop message: ``True`` latches the stop, ``False`` releases it."""
        if active and not self._estop:
            self._estop = True
            self._released_at = None
        elif not active and self._estop:
            self._estop = False
            self._released_at = now
        self.update(now)

    @property
    def estop_active(self) -> bool:
        return self._estop

    # ---- state -------------------------------------------------------------------------------------
    def update(self, now: float) -> SafetyMode:
        """The mode at ``now`` (call every stream period; inputs call it too)."""
        self.mode = self._next_mode(now)
        if self.mode in (SafetyMode.HOLD, SafetyMode.RELEASED):
            if self._hold_since is None:
                self._hold_since = now
        elif self.mode is not SafetyMode.REST:
            self._hold_since = None
        return self.mode

    def _next_mode(self, now: float) -> SafetyMode:
        if self._estop:
            return SafetyMode.ESTOP
        last = self._last_horizon
        if self._released_at is not None:
            if last is not None and last >= self._released_at:
                self._released_at = None  # a fresh horizon after the release: motion may resume
            else:
                # waiting for a fresh horizon; the watchdog timings run from the release
                return self._stale_mode(now, SafetyMode.RELEASED)
        if last is None:  # not armed yet: the planner's idle behaviour
            return SafetyMode.RUNNING
        if now - last <= self.timeout_s:
            return SafetyMode.RUNNING
        return self._stale_mode(now, SafetyMode.HOLD)

    def _stale_mode(self, now: float, holding: SafetyMode) -> SafetyMode:
        if self.mode is SafetyMode.REST:
            return SafetyMode.REST
        hold_start = self._hold_since if self._hold_since is not None else now
        if now - hold_start >= self.hold_s - 1e-9:  # 1 ns: float sums of stamps
            return SafetyMode.REST
        return holding
