"""Live synthesis of motion-parameter horizons from a syllable stream (Levine 2009, sections 5.5 and 7.1).

Section 7.1: each new syllable is fed to the model as soon as it is observed; the model synthesises the
motion parameters with the online inference of section 5.5 and "predicts future parameters for a fixed
number of time steps using the transition model". :class:`OnlineSynthesizer` wires
:class:`gesture_model.online_grid.OnlineGrid` (syllables -> complete steps x_t) to
:class:`gesture_model.inference.OnlineDecoder` (x_t -> state distribution, alpha_t / gamma_t / hybrid)
and builds the horizon the node publishes. It is ROS-free: times are seconds on the grid clock.

The horizon (:class:`HorizonPrediction`) always starts at the first step not yet complete, ``k0``:

* leading *observed* steps: the open steps the newest syllables already reach (their x over the part
  heard so far, :meth:`OnlineGrid.partial_steps`) are run through a copy of the decoder, so a new
  syllable changes the prediction at once without committing a half-heard step to the decoder state;
  each such step's moments are those of the selection distribution's output mixture;
* the rest: the state distribution propagated by the transition matrix, ``p_{t+k} = p_t A^k``, with
  mixture means and variances (:func:`gesture_model.inference.horizon_moments`).

That is ``output="posterior_mean"``, the default (:data:`gesture_model.inference.DEFAULT_ONLINE_OUTPUT`); with
``output="state_mean"`` (the report's choice) each step is read as one state's output instead: the selected
state's for observed steps, the most probable propagated state's for the rest. A model file written by
``gesture-train`` states the reading it was validated with in its ``online_output`` setting.

Silence. Steps with no syllable are filled at the silence floor by the grid and reach the decoder like
any other once complete. After ``silence_timeout_s`` without a syllable the synthesiser is *in silence*
(when no voice activity is heard; with it, see :meth:`OnlineSynthesizer.set_voice_activity`: the voice
stopping is the silence, and a syllable still being spoken is not, however long it lasts):
the predicted steps assume the silence continues (silence x is fed to the decoder copy instead of
propagating the transitions alone), so the horizon decays toward the model's *resting state*, its
response to sustained silence (:meth:`OnlineSynthesizer.resting_output`).

Clock jumps: a clock that goes back by more than one step (a restarted simulation) or forward by more
than ``max_catch_up_s`` restarts the grid and the decoder at the current step.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from gesture_model.inference import (
    DEFAULT_ONLINE_OUTPUT,
    ONLINE_MODES,
    OUTPUTS,
    OnlineDecoder,
    StateSpaceModel,
    horizon_moments,
)
from gesture_model.online_grid import GridStep, OnlineGrid, Syllable, Verdict

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class HorizonPrediction:
    """Predicted y for ``n`` consecutive steps starting at grid step ``first_step`` (section 7.1)."""

    first_step: int
    first_step_start_s: float
    step_s: float
    #: (n, 5) per-step mean of (T, V, D, A, C), original units
    means: FloatArray
    #: (n, 5) per-step standard deviation
    stddevs: FloatArray
    #: leading steps that include heard (partial) speech, rather than prediction alone
    n_observed: int
    last_syllable_seq: int
    in_silence: bool


def first_open_step(now_s: float, lateness_s: float, steps_per_second: float) -> int:
    """Where a stream that starts at ``now_s`` begins: the step ``lateness_s`` back, so a syllable whose
    message arrives within the allowance still counts (it ended before its message was sent)."""
    return math.floor((now_s - lateness_s) * steps_per_second)


def mixture_moments(state_probs: FloatArray, means: FloatArray, variances: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Mean and per-parameter variance of the output mixture ``sum_i p(i) N(mu_i, sigma_i^2)``."""
    mean = state_probs @ means
    second = state_probs @ (variances + means**2)
    return mean, np.maximum(second - mean**2, 0.0)


class OnlineSynthesizer:
    """Syllables in, horizons out, for one speaker stream (see the module docstring)."""

    def __init__(
        self,
        model: StateSpaceModel,
        grid: OnlineGrid,
        mode: str = "alpha",
        horizon_steps: int = 9,
        silence_timeout_s: float = 1.0,
        max_catch_up_s: float = 10.0,
        output: str = DEFAULT_ONLINE_OUTPUT,
        voice_timeout_s: float = 1.5,
    ) -> None:
        if output not in OUTPUTS:
            raise ValueError(f"output must be one of {OUTPUTS}, got {output!r}")
        if mode not in ONLINE_MODES:
            raise ValueError(f"inference mode must be one of {ONLINE_MODES}, got {mode!r}")
        if not (isinstance(horizon_steps, int) and horizon_steps >= 1):
            raise ValueError(f"horizon_steps must be an integer >= 1, got {horizon_steps!r}")
        if not (math.isfinite(silence_timeout_s) and silence_timeout_s > 0):
            raise ValueError(f"silence_timeout_s must be > 0 seconds, got {silence_timeout_s!r}")
        if not (math.isfinite(voice_timeout_s) and voice_timeout_s > 0):
            raise ValueError(f"voice_timeout_s must be > 0 seconds, got {voice_timeout_s!r}")
        self.model = model
        self.grid = grid
        self.mode = mode
        #: how each horizon step is read: the α-weighted mixture ("posterior_mean") or the selected state
        self.output = output
        self.horizon_steps = horizon_steps
        self.silence_timeout_s = float(silence_timeout_s)
        self.max_catch_up_s = float(max_catch_up_s)
        self.decoder = OnlineDecoder(model, mode=mode)
        self._output_means = np.asarray(model.output_means_, dtype=float)
        self._output_variances = np.asarray(model.output_variances_, dtype=float)
        self._transmat = np.asarray(model.transmat_, dtype=float)
        self.started_s = grid.open_from_s
        #: the prosody node's voice activity, when heard (None: silence by ``silence_timeout_s`` alone)
        self.voice_active: bool | None = None
        #: when the voice last became active (grid seconds)
        self.voice_on_s = -math.inf
        #: with the voice active, a silence all the same after this long without a syllable (a stuck detector)
        self.voice_timeout_s = float(voice_timeout_s)
        self.last_now_s = -math.inf
        self.steps_decoded = 0
        self.restarts = 0

    # ------------------------------------------------------------------------------------------ input
    def add_syllable(self, syllable: Syllable, now_s: float) -> Verdict:
        """Offer one syllable; complete steps are decoded at once. The verdict says if it was kept."""
        self.tick(now_s)
        verdict = self.grid.add(syllable, now_s)
        if verdict.accepted:
            self._decode(self.grid.advance(now_s))
        return verdict

    def tick(self, now_s: float) -> int:
        """Advance the clock: decode every step that became complete; returns how many."""
        step_s = self.grid.step_s
        if now_s < self.last_now_s - step_s or self.grid.due_steps(now_s) * step_s > self.max_catch_up_s:
            self.restart(now_s)
        self.last_now_s = max(self.last_now_s, now_s) if math.isfinite(self.last_now_s) else now_s
        return self._decode(self.grid.advance(now_s))

    def restart(self, now_s: float) -> None:
        """Forget the stream; continue with the oldest step a syllable arriving now may still add to."""
        self.grid.restart(first_open_step(now_s, self.grid.lateness_s, self.grid.steps_per_second))
        self.decoder.reset()
        self.started_s = self.grid.open_from_s
        self.last_now_s = now_s
        self.restarts += 1

    def _decode(self, steps: list[GridStep]) -> int:
        for step in steps:
            self.decoder.step(step.x)
        self.steps_decoded += len(steps)
        return len(steps)

    # ------------------------------------------------------------------------------------------ output
    def set_voice_activity(self, active: bool, now_s: float) -> bool:
        """The voice detector's state at ``now_s`` (the prosody node's ``voice_activity``). From the first call
        on, silence follows the voice: it begins when the voice stops (the detector's hangover after the last
        voiced frame, without waiting for ``silence_timeout_s``), and a syllable in progress, which is only
        published when it ends, is speech however long it lasts (unless no syllable comes for
        ``voice_timeout_s``). Returns whether :meth:`in_silence` changed (the horizon to publish then)."""
        before = self.in_silence(now_s)
        if active and self.voice_active is not True:
            self.voice_on_s = now_s
        self.voice_active = bool(active)
        return self.in_silence(now_s) != before

    def in_silence(self, now_s: float) -> bool:
        """No syllable has ended within the last ``silence_timeout_s`` (or none since the start); with voice
        activity heard, the voice is off (or no syllable for ``voice_timeout_s`` while it is on)."""
        if self.voice_active is None:
            return now_s > self.silence_starts_s()
        if not self.voice_active:
            return True
        return now_s > max(self.grid.latest_end_s, self.started_s, self.voice_on_s) + self.voice_timeout_s

    def silence_starts_s(self) -> float:
        """When :meth:`in_silence` turns true if no syllable arrives before: a node publishes a horizon then,
        so a listener learns of the silence when it starts, not at the next grid step. With voice activity
        heard, the voice stopping publishes it (:meth:`set_voice_activity`); this is the stuck-detector time."""
        if self.voice_active is not None:
            return max(self.grid.latest_end_s, self.started_s, self.voice_on_s) + self.voice_timeout_s
        return max(self.grid.latest_end_s, self.started_s) + self.silence_timeout_s

    def silence_x(self) -> FloatArray:
        """x_t of a silent step: F0 carried, no pitch movement, intensity at the silence floor."""
        return np.array([self.grid.carried_f0_hz, 0.0, self.grid.silence_floor])

    def horizon(self, now_s: float) -> HorizonPrediction:
        """The prediction for the ``horizon_steps`` steps from the first open step on."""
        n = self.horizon_steps
        silent = self.in_silence(now_s)
        observed = [] if silent else self.grid.partial_steps()[:n]
        means = np.empty((n, self._output_means.shape[1]))
        variances = np.empty_like(means)
        if observed or silent:
            decoder = self.decoder.copy()
            inputs = [s.x for s in observed] if not silent else [self.silence_x()] * n
            for k, x in enumerate(inputs):
                result = decoder.step(x)
                means[k], variances[k] = self._moments(result.state_probs, result.state)
            start = decoder.state_probs
        else:
            start = self.decoder.state_probs
        done = len(observed) if not silent else n
        if done < n:
            p = np.asarray(self.model.startprob_, dtype=float) if start is None else start
            rest = horizon_moments(p, self._transmat, self._output_means, self._output_variances, n - done,
                                   self.output)
            means[done:], variances[done:] = rest.means, rest.variances
        return HorizonPrediction(
            first_step=self.grid.next_step,
            first_step_start_s=self.grid.open_from_s,
            step_s=self.grid.step_s,
            means=means,
            stddevs=np.sqrt(variances),
            n_observed=len(observed),
            last_syllable_seq=self.grid.last_seq,
            in_silence=silent,
        )

    def _moments(self, state_probs: FloatArray, state: int) -> tuple[FloatArray, FloatArray]:
        if self.output == "state_mean":
            return self._output_means[state], self._output_variances[state]
        return mixture_moments(state_probs, self._output_means, self._output_variances)

    def resting_output(self, n_steps: int = 200) -> FloatArray:
        """The model's resting state: mean y after ``n_steps`` of silence from the state prior (5,)."""
        decoder = OnlineDecoder(self.model, mode=self.mode)
        x = np.array([self.grid.initial_f0_hz, 0.0, self.grid.silence_floor])
        for _ in range(n_steps):
            result = decoder.step(x)
        return mixture_moments(result.state_probs, self._output_means, self._output_variances)[0]
