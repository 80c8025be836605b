"""What a replay publishes and when: the schedule of recorded messages on the wall clock, its
timing error, and topic remapping.

A message recorded at bag time ``t`` (ns) is due at wall time

    due(t) = wall_start + (t - bag_start) / rate        (rate > 0)

so ``rate = 1`` reproduces the recorded intervals and ``rate = 4`` plays four times faster.
``rate = 0`` means as fast as possible: every message is due immediately. Looping adds the bag's
duration to the bag time of each further pass, so replayed time (and /clock) keeps increasing.
Pausing shifts ``wall_start`` by the paused wall time, so no message is skipped or bunched.

The timing error of a message is ``published_at - due`` (seconds, >= 0 up to scheduler noise);
:func:`timing_summary` gives its p50/p99/max.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

_NS = 1e-9


class ReplaySchedule:
    """Maps bag time (ns) to monotonic wall time (s) at a playback rate."""

    def __init__(self, bag_start_ns: int, rate: float, wall_start_s: float) -> None:
        if not (math.isfinite(rate) and rate >= 0):
            raise ValueError(f"replay rate must be >= 0 (0 = as fast as possible), got {rate}")
        self.bag_start_ns = int(bag_start_ns)
        self.rate = float(rate)
        self.wall_start_s = float(wall_start_s)
        self._paused_at: float | None = None

    @property
    def as_fast_as_possible(self) -> bool:
        return self.rate == 0.0

    @property
    def paused(self) -> bool:
        return self._paused_at is not None

    def due_s(self, bag_time_ns: int) -> float:
        """Wall time at which the message recorded at ``bag_time_ns`` should be published."""
        if self.as_fast_as_possible:
            return -math.inf
        return self.wall_start_s + (bag_time_ns - self.bag_start_ns) * _NS / self.rate

    def bag_time_ns(self, wall_s: float) -> int:
        """Replayed bag time at wall time ``wall_s`` (the /clock value between messages)."""
        if self.as_fast_as_possible:
            raise ValueError("bag time is not defined by the wall clock when replaying as fast as possible")
        if self._paused_at is not None:
            wall_s = self._paused_at
        return self.bag_start_ns + round((wall_s - self.wall_start_s) * self.rate * 1e9)

    def pause(self, wall_s: float) -> None:
        if self._paused_at is None:
            self._paused_at = wall_s

    def resume(self, wall_s: float) -> None:
        if self._paused_at is not None:
            self.wall_start_s += wall_s - self._paused_at
            self._paused_at = None


@dataclass(frozen=True)
class TimingSummary:
    """Lateness of published messages against their schedule, in milliseconds."""

    count: int
    p50_ms: float
    p99_ms: float
    max_ms: float

    def __str__(self) -> str:
        if self.count == 0:
            return "no timed messages"
        return (f"timing error over {self.count} messages: p50 {self.p50_ms:.3f} ms, "
                f"p99 {self.p99_ms:.3f} ms, max {self.max_ms:.3f} ms")


def timing_summary(errors_s: ArrayLike) -> TimingSummary:
    """p50/p99/max of ``published_at - due`` (seconds in, milliseconds out)."""
    errors = np.asarray(errors_s, dtype=float).reshape(-1)
    if errors.size == 0:
        return TimingSummary(0, math.nan, math.nan, math.nan)
    p50, p99 = np.percentile(errors, [50, 99]) * 1e3
    return TimingSummary(int(errors.size), float(p50), float(p99), float(errors.max() * 1e3))


def parse_remaps(remaps: list[str]) -> dict[str, str]:
    """``["/a:=/b", ...]`` -> ``{"/a": "/b"}``; ValueError naming the bad entry."""
    result: dict[str, str] = {}
    for entry in remaps:
        source, separator, target = entry.partition(":=")
        if not separator or not source.strip() or not target.strip():
            raise ValueError(f"remap {entry!r}: expected 'from:=to'")
        result[source.strip()] = target.strip()
    return result
