"""Throttled warnings: at most one message per key per interval, with a count of the ones held back.

rclpy's ``logger.warning(..., throttle_duration_sec=...)`` throttles one call site and says nothing about
what it dropped; a node that drops bad messages wants one warning per *kind* of problem (per message
field, say) and to know how many it did not show.
"""

from __future__ import annotations

import time
from collections.abc import Callable


class ThrottledWarnings:
    """At most one message per key every ``interval_s`` (counts the ones held back); ``emit`` shows one.

    ``now`` is any monotonic clock in seconds (a node's sim time, say); :func:`time.monotonic` if omitted.
    """

    def __init__(self, interval_s: float, emit: Callable[[str], object]) -> None:
        self.interval_s = interval_s
        self.emit = emit
        self._last: dict[str, float] = {}
        self._held: dict[str, int] = {}

    def warn(self, key: str, text: str, now: float | None = None) -> bool:
        """Emit ``text`` unless ``key`` was emitted less than ``interval_s`` ago; True if emitted."""
        now = time.monotonic() if now is None else now
        last = self._last.get(key)
        if last is not None and now - last < self.interval_s:
            self._held[key] = self._held.get(key, 0) + 1
            return False
        held = self._held.pop(key, 0)
        self._last[key] = now
        self.emit(text + (f" ({held} more like it since the last warning)" if held else ""))
        return True
