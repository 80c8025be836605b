"""The node's processing chain without ROS: audio chunks in, stamped syllables and frames out.

ProsodyStream (progressive analysis, report section 4.2) -> SpeakerNormalizer (the "calibration period" of
section 4.1) -> audio time mapped to ROS time (:class:`AudioTimeline`) -> running ``seq``.
Times are integer nanoseconds of the ROS clock; audio times are seconds since the current stream began.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass, field

import numpy as np

from prosody_audio.config import ProsodyConfig
from prosody_audio.emphasis import EmphasisDetector
from prosody_audio.normalization import NormalizedProsody, SpeakerNormalizer
from prosody_audio.stream import FrameBlock, ProsodyStream, Syllable

_NS = 1_000_000_000


class AudioTimeline:
    """Audio time (s since the stream began) -> ROS time (ns), piecewise from anchors.

    An anchor says "the sample at audio time ``a`` was captured at ROS time ``r``". A time maps through
    the latest anchor at or before it (the first anchor for earlier times), at one second per second:
    clock drift and gaps between message stamps are absorbed at every anchor instead of accumulating.
    File mode sets one anchor (t=0 -> the node clock at start), topic mode one per message (its header
    stamp), microphone mode one at the first block.
    """

    def __init__(self, max_anchors: int = 4096) -> None:
        self.max_anchors = max_anchors
        self._audio_s: list[float] = []
        self._ros_ns: list[int] = []

    def __len__(self) -> int:
        return len(self._audio_s)

    def add_anchor(self, audio_s: float, ros_ns: int) -> None:
        if self._audio_s and audio_s < self._audio_s[-1]:
            raise ValueError(f"anchors must be added in audio-time order: {audio_s} < {self._audio_s[-1]}")
        self._audio_s.append(audio_s)
        self._ros_ns.append(int(ros_ns))
        if len(self._audio_s) > self.max_anchors:  # old anchors are only needed for old syllables
            del self._audio_s[: self.max_anchors // 2]
            del self._ros_ns[: self.max_anchors // 2]

    def to_ros_ns(self, audio_s: float) -> int:
        if not self._audio_s:
            raise RuntimeError("AudioTimeline has no anchor yet")
        index = max(0, bisect.bisect_right(self._audio_s, audio_s) - 1)
        return self._ros_ns[index] + round((audio_s - self._audio_s[index]) * _NS)

    def clear(self) -> None:
        self._audio_s.clear()
        self._ros_ns.clear()


#: voice activity's hangover (s): short, so the model's silence (and the character's rest) begins in a
#: phrase pause, not a third of a second into it; long enough to bridge unvoiced consonants
DEFAULT_VAD_HANGOVER_S = 0.1


class VoiceActivityTracker:
    """Voice activity from the pitch track's voiced flags, with a hangover.

    Active from the first voiced frame; inactive once ``hangover_s`` has passed without a voiced frame
    (bridges unvoiced consonants and short pauses inside an utterance).
    """

    def __init__(self, hangover_s: float = DEFAULT_VAD_HANGOVER_S) -> None:
        if hangover_s < 0:
            raise ValueError(f"hangover_s must be >= 0, got {hangover_s}")
        self.hangover_s = hangover_s
        self.reset()

    def reset(self) -> None:
        self.active = False
        self._last_voiced_s = -math.inf

    def update(self, times_s: np.ndarray, voiced: np.ndarray) -> list[tuple[float, bool]]:
        """Changes ``(frame time, now active)`` over the given frames, in time order."""
        changes = []
        for time_s, is_voiced in zip(np.asarray(times_s, float), np.asarray(voiced, bool), strict=True):
            if is_voiced:
                self._last_voiced_s = time_s
                if not self.active:
                    self.active = True
                    changes.append((float(time_s), True))
            elif self.active and time_s - self._last_voiced_s > self.hangover_s:
                self.active = False
                changes.append((float(time_s), False))
        return changes


@dataclass(frozen=True)
class StampedSyllable:
    """A syllable ready to publish: features, normalised features, ROS times, running number."""

    seq: int
    syllable: Syllable
    normalized: NormalizedProsody
    start_ns: int
    end_ns: int
    peak_ns: int


@dataclass(frozen=True)
class StampedFrames:
    """Per-frame 100 Hz tracks with ROS stamps (``f0_hz`` NaN where unvoiced)."""

    stamps_ns: np.ndarray
    f0_hz: np.ndarray
    intensity_db: np.ndarray
    voiced: np.ndarray


@dataclass(frozen=True)
class PipelineOutput:
    syllables: list[StampedSyllable]
    frames: StampedFrames
    voice_activity: list[tuple[int, bool]]  # (ROS time ns, active) changes
    #: ROS times (ns) of emphasis onsets among the frames (:mod:`prosody_audio.emphasis`)
    emphasis_onsets: list[int] = field(default_factory=list)


class ProsodyPipeline:
    """Stream analysis + speaker normalisation + ROS stamps for one audio source.

    ``seq`` counts syllables from 0 for the life of the pipeline; :meth:`restart` (new sample rate) starts
    a new analysis stream and clears the timeline but keeps ``seq`` and the speaker statistics.
    """

    def __init__(
        self,
        sample_rate: int,
        config: ProsodyConfig | None = None,
        calibration_syllables: int = 20,
        vad_hangover_s: float = DEFAULT_VAD_HANGOVER_S,
    ) -> None:
        self.config = config if config is not None else ProsodyConfig()
        self.config.validate()
        self.normalizer = SpeakerNormalizer(calibration_syllables=calibration_syllables)
        self.voice_activity = VoiceActivityTracker(vad_hangover_s)
        self.emphasis = EmphasisDetector(frame_period_s=self.config.time_step_s)
        self.timeline = AudioTimeline()
        self.next_seq = 0
        self.restart(sample_rate)

    def restart(self, sample_rate: int) -> None:
        """Begin a new analysis stream at ``sample_rate`` (audio time back to 0, no anchors)."""
        self.sample_rate = int(sample_rate)
        self.stream = ProsodyStream(self.sample_rate, self.config)
        self.timeline.clear()
        self.voice_activity.reset()
        self.emphasis.reset()
        self.samples_pushed = 0

    @property
    def audio_time_s(self) -> float:
        """Audio time just after the last sample pushed."""
        return self.samples_pushed / self.sample_rate

    def reset_speaker(self) -> None:
        """Forget the speaker statistics: normalised values and the emphasis level recalibrate."""
        self.normalizer.reset()
        self.emphasis.reset()

    def push(self, samples: np.ndarray) -> PipelineOutput:
        """Analyse the next samples (the timeline must hold an anchor at or before them)."""
        syllables, frames = self.stream.push(np.asarray(samples, dtype=np.float64))
        self.samples_pushed += len(samples)
        return self._stamp(syllables, frames)

    def finish(self) -> PipelineOutput:
        """End of input: flush the last syllable and frames; the stream must be restarted to reuse."""
        syllables, frames = self.stream.finish()
        return self._stamp(syllables, frames)

    def _stamp(self, syllables: list[Syllable], frames: FrameBlock) -> PipelineOutput:
        stamped = []
        for syllable in syllables:
            normalized = self.normalizer.update(syllable)
            stamped.append(
                StampedSyllable(
                    seq=self.next_seq,
                    syllable=syllable,
                    normalized=normalized,
                    start_ns=self.timeline.to_ros_ns(syllable.start_s),
                    end_ns=self.timeline.to_ros_ns(syllable.end_s),
                    peak_ns=self.timeline.to_ros_ns(syllable.peak_s),
                )
            )
            self.next_seq += 1
        times_s = np.asarray(frames.times_s, dtype=np.float64)
        stamps_ns = np.array([self.timeline.to_ros_ns(float(t)) for t in times_s], dtype=np.int64)
        voiced = np.asarray(frames.voiced, dtype=bool)
        changes = [
            (self.timeline.to_ros_ns(time_s), active)
            for time_s, active in self.voice_activity.update(times_s, voiced)
        ]
        intensity = np.asarray(frames.intensity_db, float)
        onsets = [self.timeline.to_ros_ns(t) for t in self.emphasis.update(times_s, intensity, voiced)]
        return PipelineOutput(
            stamped,
            StampedFrames(stamps_ns, np.asarray(frames.f0_hz, float), intensity, voiced),
            changes,
            onsets,
        )
