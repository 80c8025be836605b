"""The model node's work on ROS time, ROS-free: when the grid starts, what a tick and a syllable publish.

:class:`SynthesisSession` holds one :class:`gesture_model.online_synthesis.OnlineSynthesizer` and the
clock conventions of the ``gesture_model`` node (sections 5.5 and 7.1): times are integer nanoseconds of
ROS time; at the first reading the grid's *epoch* is that whole second of ROS time, and the grid opens
``lateness_s`` before it (:func:`gesture_model.online_synthesis.first_open_step`). A grid tick
(:meth:`SynthesisSession.tick`) decodes the steps that became complete and returns the horizon to
publish; a syllable (:meth:`SynthesisSession.add_syllable`) returns its verdict and, when accepted, the
horizon to publish. The node calls it from its timer and its subscription; the in-process replay
(:mod:`gesture_bag.lockstep_replay`) calls it at the same ROS times, so both publish the same horizons.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from gesture_model.inference import DEFAULT_ONLINE_OUTPUT, StateSpaceModel
from gesture_model.online_grid import FEATURE_RANGES, OnlineGrid, Syllable, Verdict
from gesture_model.online_synthesis import HorizonPrediction, OnlineSynthesizer, first_open_step

NS_PER_S = 1_000_000_000


@dataclass(frozen=True)
class SessionSettings:
    """The node parameters the synthesis depends on (``config/gesture_model.yaml``)."""

    silence_floor: float
    initial_f0_hz: float
    prosody_features: str = "raw"
    steps_per_second: float = 3.0
    lateness_s: float = 0.8
    inference_mode: str = "alpha"
    horizon_steps: int = 9
    silence_timeout_s: float = 1.0
    #: how horizon steps are read (the model file's ``settings.online_output``; gesture_model.inference.OUTPUTS)
    online_output: str = DEFAULT_ONLINE_OUTPUT


class SynthesisSession:
    """Syllables and ticks at ROS times (ns) in, horizons out (see the module docstring)."""

    def __init__(self, model: StateSpaceModel, settings: SessionSettings) -> None:
        if settings.prosody_features not in FEATURE_RANGES:
            raise ValueError(f"prosody_features must be one of {tuple(FEATURE_RANGES)}, "
                             f"got {settings.prosody_features!r}")
        self.model = model
        self.settings = settings
        self.epoch_ns: int | None = None
        self.synthesizer: OnlineSynthesizer | None = None

    def start(self, now_ns: int) -> OnlineSynthesizer:
        """The synthesizer, built at the first clock reading ``now_ns`` (> 0) and kept."""
        if self.synthesizer is not None:
            return self.synthesizer
        s = self.settings
        self.epoch_ns = now_ns - now_ns % NS_PER_S
        first = first_open_step(self.grid_s(now_ns), s.lateness_s, s.steps_per_second)
        grid = OnlineGrid(s.silence_floor, s.initial_f0_hz, s.steps_per_second, s.lateness_s, first,
                          ranges=FEATURE_RANGES[s.prosody_features])
        self.synthesizer = OnlineSynthesizer(self.model, grid, s.inference_mode, s.horizon_steps,
                                             s.silence_timeout_s, output=s.online_output)
        return self.synthesizer

    def grid_s(self, now_ns: int) -> float:
        """Seconds on the grid clock (ROS time minus the epoch)."""
        assert self.epoch_ns is not None
        return (now_ns - self.epoch_ns) / NS_PER_S

    def tick(self, now_ns: int) -> tuple[HorizonPrediction, bool]:
        """A grid tick at ``now_ns``: (the horizon to publish, whether a clock jump restarted the stream)."""
        synthesizer = self.start(now_ns)
        restarts = synthesizer.restarts
        now_s = self.grid_s(now_ns)
        synthesizer.tick(now_s)
        return synthesizer.horizon(now_s), synthesizer.restarts != restarts

    def seconds_until_silence(self, now_ns: int) -> float:
        """Seconds from ``now_ns`` until the horizon turns ``in_silence`` if no syllable arrives (a node
        publishes then: :meth:`OnlineSynthesizer.silence_starts_s`)."""
        synthesizer = self.start(now_ns)
        return synthesizer.silence_starts_s() - self.grid_s(now_ns)

    def voice_activity(self, active: bool, now_ns: int) -> HorizonPrediction | None:
        """The voice detector's state received at ``now_ns``: the horizon to publish when it turns the silence
        on or off (:meth:`OnlineSynthesizer.set_voice_activity`), else None."""
        synthesizer = self.start(now_ns)
        now_s = self.grid_s(now_ns)
        synthesizer.tick(now_s)
        return synthesizer.horizon(now_s) if synthesizer.set_voice_activity(active, now_s) else None

    def add_syllable(self, make_syllable: Callable[[int], Syllable], now_ns: int,
                     ) -> tuple[Verdict, HorizonPrediction | None]:
        """A syllable received at ``now_ns``; ``make_syllable(epoch_ns)`` gives it on the grid clock.
        Returns its verdict and the horizon to publish (None when it was dropped)."""
        synthesizer = self.start(now_ns)
        assert self.epoch_ns is not None
        now_s = self.grid_s(now_ns)
        verdict = synthesizer.add_syllable(make_syllable(self.epoch_ns), now_s)
        return verdict, synthesizer.horizon(now_s) if verdict.accepted else None
