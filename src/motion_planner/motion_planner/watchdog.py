"""Watchdog, e-stop and deadman state machine of the planner node, ROS-free.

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

* ``STARTING`` -- the node has just started and has not heard the e-stop state yet: hold still (a
  restarted planner must not move while an e-stop is latched somewhere). It ends when an e-stop message
  arrives (``true``: ESTOP; ``false``: as released) or, unless ``require_release``, when ``start_held_s``
  has passed without one (nobody publishes an e-stop). While an e-stop publisher is known to be there
  but its state has not arrived (:meth:`SafetySupervisor.on_estop_publisher`: on a busy machine DDS
  delivers a latched state seconds after discovery), the hold lasts up to ``start_held_max_s``. With
  ``require_release`` only an explicit ``false`` ends it.
* ``DEADMAN`` -- the deadman is enabled (``deadman_timeout_s`` > 0) and no ``true`` heartbeat arrived
  within that time (or the last one was ``false``): decelerate at the acceleration limit, hold. Motion
  resumes, as after an e-stop release, once heartbeats are back *and* a fresh horizon arrived.

A horizon arriving in HOLD or REST resumes motion (``RUNNING``); the stream restarts from where the
robot is, so the resume is smooth. The e-stop wins over everything, then the start hold, then the deadman.
"""

from __future__ import annotations

import enum
import json
import math
import os
from pathlib import Path


class SafetyMode(enum.Enum):
    RUNNING = "running"
    HOLD = "hold"
    REST = "rest"
    ESTOP = "estop"
    RELEASED = "released"
    STARTING = "starting"
    DEADMAN = "deadman"

    @property
    def moving(self) -> bool:
        """True when the animation plays (every other mode stops or rests the robot)."""
        return self is SafetyMode.RUNNING


class SafetySupervisor:
    """Watchdog + e-stop latch (see the module docstring). Times are seconds on the caller's clock."""

    def __init__(self, timeout_s: float, hold_s: float, start_held_s: float = 0.0, require_release: bool = False,
                 deadman_timeout_s: float = 0.0, start_time: float = 0.0, estop_latched: bool = False,
                 start_held_max_s: float = 10.0) -> None:
        for name, value in (("timeout_s", timeout_s), ("hold_s", hold_s)):
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"watchdog {name} must be a positive number of seconds, got {value}")
        for name, value in (("start_held_s", start_held_s), ("deadman_timeout_s", deadman_timeout_s),
                            ("start_held_max_s", start_held_max_s)):
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"{name} must be a number of seconds >= 0, got {value}")
        self.timeout_s = float(timeout_s)
        self.hold_s = float(hold_s)
        self.start_held_s = float(start_held_s)
        self.start_held_max_s = max(float(start_held_max_s), self.start_held_s)
        self._publisher_seen = False  # an e-stop publisher is in the graph (its state may be on its way)
        self.require_release = bool(require_release)
        self.deadman_timeout_s = float(deadman_timeout_s)
        self.mode = SafetyMode.RUNNING
        self._last_horizon: float | None = None
        #: ``estop_latched``: an e-stop remembered from before a restart (released only by an explicit false)
        self._estop = bool(estop_latched)
        self._released_at: float | None = None
        self._hold_since: float | None = None
        self._started_at = float(start_time)
        self._starting = (self.start_held_s > 0 or self.require_release) and not self._estop
        self._last_heartbeat: float | None = None
        self._deadman_released = False
        self.update(start_time)

    # ---- inputs ------------------------------------------------------------------------------------
    def on_horizon(self, now: float) -> None:
        """A valid horizon arrived at ``now``."""
        self._last_horizon = now
        self.update(now)

    def on_estop(self, active: bool, now: float) -> bool:
        """An e-stop message: ``True`` latches the stop, ``False`` releases it (and ends the start hold).
        Returns whether the state changed (the first message a starting planner hears counts as a change)."""
        changed = self._starting or active != self._estop
        self._starting = False
        if active and not self._estop:
            self._estop = True
            self._released_at = None
        elif not active and self._estop:
            self._estop = False
            self._released_at = now
        self.update(now)
        return changed

    def on_estop_publisher(self, present: bool, now: float) -> None:
        """Whether an e-stop publisher is in the graph (asked while starting): one that is there but has not
        been heard keeps the start hold, up to ``start_held_max_s``."""
        self._publisher_seen = bool(present)
        self.update(now)

    @property
    def starting(self) -> bool:
        return self._starting

    def on_heartbeat(self, enabled: bool, now: float) -> None:
        """A deadman message: ``True`` keeps the arm enabled for ``deadman_timeout_s``; ``False`` stops it."""
        self._last_heartbeat = now if enabled else None
        self.update(now)

    def _deadman_tripped(self, now: float) -> bool:
        if self.deadman_timeout_s <= 0:
            return False
        return self._last_heartbeat is None or now - self._last_heartbeat > self.deadman_timeout_s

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
        if self._starting:
            held = now - self._started_at
            limit = self.start_held_max_s if self._publisher_seen else self.start_held_s
            if self.require_release or held < limit:
                return SafetyMode.STARTING
            self._starting = False  # nobody published an e-stop state: nothing to wait for
        if self._deadman_tripped(now):
            self._deadman_released = True
            return SafetyMode.DEADMAN
        if self._deadman_released:
            self._deadman_released = False
            self._released_at = now  # heartbeats are back: like an e-stop release, wait for a fresh horizon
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


def read_latched_estop(path: str | Path) -> bool:
    """Whether the e-stop state file at ``path`` holds a latched e-stop (a missing file: none).

    The file is JSON, ``{"estop": true}`` or ``{"estop": false}``; anything else raises ValueError naming
    the file, so a corrupt file never silently releases a stop."""
    path = Path(path)
    if not path.exists():
        return False
    try:
        document = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as error:
        raise ValueError(f"e-stop state file {path}: not readable JSON ({error})") from None
    if not isinstance(document, dict) or not isinstance(document.get("estop"), bool):
        raise ValueError(f"e-stop state file {path}: expected {{\"estop\": true|false}}, got {document!r}")
    return bool(document["estop"])


def write_latched_estop(path: str | Path, active: bool) -> None:
    """Record the e-stop state at ``path`` (atomically: a crash mid-write leaves the old state)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    partial = path.with_name(path.name + ".partial")
    partial.write_text(json.dumps({"estop": bool(active)}) + "\n")
    os.replace(partial, path)


def persist_estop(path: str | Path, active: bool) -> str | None:
    """:func:`write_latched_estop`, reporting a failure instead of raising it: the stop itself holds in
    memory, only its survival of a restart is lost. Returns the problem, or None."""
    try:
        write_latched_estop(path, active)
    except OSError as error:
        return f"cannot write {path}: {error}"
    return None
