"""The planner's closed loop: re-plan from the measured joint state when the arm is off the plan.

The arm is *off* when the measured pose at time t is further than ``tolerance_rad`` (on some joint)
from every pose it was commanded in ``[t - lag_s, t]``: a servo lags its setpoint, so a pose the plan
passed less than ``lag_s`` ago is still on the plan. Then the stream restarts from the measured
position and velocity, on the points' grid (:meth:`SafeStream.grid_time`), at most once per ``lag_s``
(the servo needs that long to answer the new plan). Causes: a late or rejected message, a lagging
controller, a pause, a restart.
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


class ClosedLoop:
    """Keeps the latest measured state; :meth:`update` re-plans ``safe`` from it when the arm is off."""

    def __init__(self, tolerance_rad: float, lag_s: float, period_s: float) -> None:
        self.tolerance_rad = float(tolerance_rad)  # 0: off
        self.lag_s = float(lag_s)
        self.period_s = float(period_s)
        self.measured: tuple[float, np.ndarray, np.ndarray] | None = None  # (stream time, q, v)
        self.replans = 0
        self.stale_checks = 0  # checks skipped: the newest measurement was too old to re-plan from
        self._last_replan = -math.inf

    def measure(self, t: float, positions: np.ndarray, velocities: np.ndarray) -> None:
        self.measured = (float(t), np.asarray(positions, dtype=float), np.asarray(velocities, dtype=float))

    def update(self, safe: SafeStream, now: float) -> Replan | None:
        """Re-plan ``safe`` from the measured state if the arm is off the plan; returns the re-plan, if any."""
        if self.tolerance_rad <= 0 or self.measured is None or now - self._last_replan < max(self.lag_s,
                                                                                                self.period_s):
            return None
        t, q, v = self.measured
        if not now - max(self.lag_s, 2 * self.period_s) <= t <= now + 1e-9:
            self.stale_checks += 1
            return None  # no fresh measurement: the stall check covers a receiver that went quiet
        off, joint = safe.deviation(t, q, self.lag_s)
        if off <= self.tolerance_rad:
            return None
        restart = safe.grid_time(now)
        safe.restart_from(restart, q + v * (restart - t), v)
        self._last_replan = now
        self.replans += 1
        return Replan(off, joint)
