"""How the planner's stream is paced against the ROS clock, in its three modes.

- ``ros``: real time. A timer every point period on the ROS clock sends the next look-ahead.
- ``sim`` (``use_sim_time``, a replay's ``/clock``, possibly many times real time): points are one per
  period of sim time, planned by sim time, but the timer runs on the steady clock -- a timer on a fast
  /clock would fire once per sim period (2000 callbacks per wall second at 20x), each sending a chunk
  the next one mostly repeats. Each tick sends every point not sent yet up to ``lookahead_s`` x the
  clock's rate ahead (:class:`~motion_planner.trajectory_stream.ClockRate`,
  :meth:`~motion_planner.trajectory_stream.SafeStream.catch_up_chunk`), so the work follows sim seconds;
  the horizon age/lead tolerances (wall-clock delays) scale by the rate too.
- ``lockstep`` (a lockstep replay, with ``use_sim_time``): a tick every ``lookahead_s`` of ROS time,
  which the replay advances only when every node has consumed what was due; no wall clock anywhere.
"""

from __future__ import annotations

import math
from typing import Literal

from motion_planner.trajectory_stream import ClockRate, HorizonLimits

Mode = Literal["ros", "sim", "lockstep"]
#: at most this many points ahead in sim time: the stream's verified-point chain must still hold a sent
#: point before ``now``
MAX_SIM_POINTS_AHEAD = 400
#: a /clock that has not moved this long (wall s) after its first message is taken as stopped
STOPPED_CLOCK_S = 0.5


class StreamClock:
    """The timer, look-ahead and start rules of one mode (module docstring)."""

    def __init__(self, mode: Mode, period_s: float, lookahead_s: float) -> None:
        self.mode = mode
        self.period_s = float(period_s)
        self.lookahead = float(lookahead_s)
        self.rate = ClockRate()
        self.first_clock_ns: int | None = None
        self._first_clock_wall = math.inf

    @property
    def timer_period_s(self) -> float:
        return self.lookahead if self.mode == "lockstep" else self.period_s

    @property
    def steady_timer(self) -> bool:
        return self.mode == "sim"

    @property
    def catches_up(self) -> bool:
        """Chunks cover every point not sent yet (sim time), not just the next look-ahead."""
        return self.mode != "ros"

    def on_clock(self, wall_s: float, clock_ns: int) -> None:
        """A /clock message (sim mode): the clock's start and its rate."""
        if self.first_clock_ns is None:
            self.first_clock_ns, self._first_clock_wall = clock_ns, wall_s
        self.rate.update(wall_s, clock_ns * 1e-9)

    def ready(self, wall_s: float) -> bool:
        """Whether the stream may start: in sim mode the first look-ahead needs the clock's rate (two /clock
        messages), or the clock has stood still since its first message."""
        return self.mode != "sim" or self.rate.measured or wall_s - self._first_clock_wall >= STOPPED_CLOCK_S

    def lookahead_s(self) -> float:
        """The look-ahead in stream time: ``lookahead_s`` of wall time at the clock's rate in sim mode."""
        if self.mode != "sim":
            return self.lookahead
        return min(self.lookahead * self.rate.rate, max(self.lookahead, MAX_SIM_POINTS_AHEAD * self.period_s))

    def horizon_limits(self, limits: HorizonLimits) -> HorizonLimits:
        if self.mode != "sim":
            return limits
        return HorizonLimits(limits.max_age_s * self.rate.rate, limits.max_lead_s * self.rate.rate)

    def start_time(self, now: float, epoch_ns: int) -> float:
        """When the stream starts: now, except in sim mode, where it is the clock's start (a replay's first
        /clock), which a fast clock has left behind by the first tick: the first chunk catches up, at most
        one look-ahead back."""
        if self.mode != "sim" or self.first_clock_ns is None:
            return now
        return min(now, max((self.first_clock_ns - epoch_ns) * 1e-9, now - self.lookahead_s()))

    def describe(self, points_per_chunk: int) -> str:
        period_ms = f"{self.period_s * 1e3:g} ms"
        if self.mode == "ros":
            return f"streaming {points_per_chunk} points every {period_ms}"
        if self.mode == "lockstep":
            return f"lockstep: one point per {period_ms} of ROS time, sent every lookahead_s of ROS time"
        return (f"use_sim_time: one point per {period_ms} of sim time, sent every {period_ms} of steady time up to "
                "lookahead_s x the /clock rate ahead")
