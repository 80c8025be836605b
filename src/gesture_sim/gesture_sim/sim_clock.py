"""Sim time and the node clock's stamps, both ways.

In real-time mode sim time runs at ``realtime_factor`` x the node clock (system time, or ``/clock``
under ``use_sim_time``) from its first valid reading t0: sim time s <-> stamp t0 + s / realtime_factor.
t0 is fixed at the first non-zero reading (under ``use_sim_time`` the clock reads 0 until the first
``/clock``, and t0 = 0 would put every stamp in 1970). Headless, the simulation is its own clock: stamps
are sim time.
"""

from __future__ import annotations


class SimClock:
    """Maps sim time to node-clock stamps and back; ``origin_s`` is t0, None until the clock has started."""

    def __init__(self, realtime_factor: float, headless: bool) -> None:
        self.realtime_factor = float(realtime_factor)
        self.headless = bool(headless)
        self.origin_s: float | None = None

    def start(self, node_clock_s: float) -> bool:
        """Fix t0 at the first non-zero reading; returns whether this reading fixed it."""
        if self.origin_s is None and not self.headless and node_clock_s > 0.0:
            self.origin_s = node_clock_s
            return True
        return False

    def target(self, node_clock_s: float) -> float:
        """The sim time the simulation should have reached at this node-clock reading (after start)."""
        assert self.origin_s is not None
        return (node_clock_s - self.origin_s) * self.realtime_factor

    def stamp_s(self, sim_time: float) -> float:
        if self.headless:
            return sim_time
        return (0.0 if self.origin_s is None else self.origin_s) + sim_time / self.realtime_factor

    def sim_time_of(self, stamp_s: float) -> float:
        """Inverse of :meth:`stamp_s`. Before the clock started the simulation has not either, so a
        trajectory stamped then starts with it (sim time 0)."""
        if self.headless:
            return stamp_s
        if self.origin_s is None:
            return 0.0
        return (stamp_s - self.origin_s) * self.realtime_factor
