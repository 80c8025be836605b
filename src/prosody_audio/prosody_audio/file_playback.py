"""When a file's audio goes to the analysis: after a start delay and enough subscribers, then either in
real time (audio time = node-clock time since the start, so ``use_sim_time`` follows ``/clock``) or as
fast as possible, in batches bounded in audio and wall time (so the node still serves its service between
batches and bursts stay within the publishers' depth).
"""

from __future__ import annotations

import time
from collections.abc import Iterator

from prosody_audio.audio_sources import AudioChunk, FileSource


class FilePlayback:
    """Paces a :class:`~prosody_audio.audio_sources.FileSource` against the node clock (module docstring)."""

    def __init__(self, source: FileSource, realtime: bool, start_delay_s: float, wait_for_subscribers: int,
                 batch_audio_s: float = 0.1, batch_wall_s: float = 0.02) -> None:
        self.source = source
        self.realtime = realtime
        self.start_delay_s = start_delay_s
        self.wait_for_subscribers = wait_for_subscribers
        self.batch_audio_s = batch_audio_s
        self.batch_wall_s = batch_wall_s
        self.origin_ns: int | None = None  # node clock of audio t = 0
        self._clock_started_ns: int | None = None  # first non-zero node clock reading (sim time may start late)

    def start(self, now_ns: int, subscribers: int) -> bool:
        """Whether playback starts at this reading (a 0 reading: use_sim_time and no /clock yet)."""
        if self.origin_ns is not None or now_ns == 0:
            return False
        if self._clock_started_ns is None:
            self._clock_started_ns = now_ns
        if now_ns - self._clock_started_ns < self.start_delay_s * 1e9 or subscribers < self.wait_for_subscribers:
            return False
        self.origin_ns = now_ns
        return True

    def due(self, now_ns: int) -> Iterator[AudioChunk]:
        """The chunks due at ``now_ns``: in real time those that have been played by now, else one batch."""
        assert self.origin_ns is not None, "due() before start()"
        if self.realtime:
            yield from self.source.chunks_until((now_ns - self.origin_ns) * 1e-9)
            return
        deadline = time.monotonic() + self.batch_wall_s
        audio_end_s = self.source.position_s + self.batch_audio_s
        while time.monotonic() < deadline and self.source.position_s < audio_end_s - 1e-9:
            chunk = self.source.next_chunk()
            if chunk is None:
                return
            yield chunk

    @property
    def exhausted(self) -> bool:
        return self.source.exhausted
