"""The hidden discourse state of the SYNTHETIC corpus and how it shapes speech and gesture.

A first-order Markov chain over phrases, one state per phrase (docs/synthetic_corpus.md):

* ``calm``     — statements at the speaker's usual pitch, range and rate, one or two moderately emphasised words,
  beats on it (and rarely elsewhere), medium amplitude, unhurried strokes, often one hand;
* ``emphatic`` — higher pitch, wider pitch range, faster and louder, two or three strongly emphasised
  words, beats on them and on other prominent syllables, large fast strokes, often both hands, nods;
* ``resting``  — listening: short, soft, low backchannels ("Mm-hm.", "Right.") followed by long pauses;
  the hands stay at rest.

:class:`SpeechStyle` holds the SSML ranges of each state (SSML ``<prosody pitch= range= rate= volume=>`` and
``<emphasis level=>``, read by ``espeak-ng -m``); :class:`GestureStyle` the gesture dynamics of each state.
Both are sampled per phrase from the state, which is what couples speech and motion.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from enum import IntEnum
from xml.sax.saxutils import escape

import numpy as np

from gesture_model.synthetic.text_bank import BACKCHANNELS, FUNCTION_WORDS, OPENERS


class DiscourseState(IntEnum):
    CALM = 0
    EMPHATIC = 1
    RESTING = 2


STATE_NAMES: tuple[str, ...] = tuple(s.name.lower() for s in DiscourseState)

#: P(next state | state), rows calm, emphatic, resting; stationary distribution about (0.50, 0.32, 0.18)
TRANSITIONS = np.array([
    [0.60, 0.25, 0.15],
    [0.35, 0.50, 0.15],
    [0.50, 0.25, 0.25],
])
INITIAL = np.array([0.7, 0.2, 0.1])


@dataclass(frozen=True)
class SpeechStyle:
    """SSML ranges (uniform) of one state; percentages as SSML writes them."""

    pitch_percent: tuple[float, float]
    range_percent: tuple[float, float]
    rate_percent: tuple[float, float]
    volume_percent: tuple[float, float]
    #: number of emphasised words (inclusive range)
    emphasis_words: tuple[int, int]
    emphasis_level: str
    #: silence after the phrase, seconds
    pause_s: tuple[float, float]
    #: the phrase is a backchannel rather than a topic sentence
    backchannel: bool


@dataclass(frozen=True)
class GestureStyle:
    """Gesture dynamics of one state (see :mod:`gesture_model.synthetic.gestures`)."""

    #: chance of a beat on an emphasised syllable, on another prominent syllable
    beat_on_emphasis: float
    beat_on_prominent: float
    #: median stroke amplitude (1 = the full stroke vector) and its log-normal spread
    amplitude: float
    amplitude_log_sd: float
    #: stroke duration range, seconds (shorter = faster)
    stroke_s: tuple[float, float]
    #: post-stroke hold range, seconds
    hold_s: tuple[float, float]
    both_hands: float
    #: head nod (neck pitch, rad) per unit amplitude
    nod_rad: float
    #: how high the hands are held (0 = low, 1 = chest height)
    space_height: float


SPEECH_STYLES: dict[DiscourseState, SpeechStyle] = {
    DiscourseState.CALM: SpeechStyle((-5, 5), (80, 110), (92, 105), (80, 100), (1, 2), "moderate", (0.3, 0.8), False),
    DiscourseState.EMPHATIC: SpeechStyle((12, 28), (140, 190), (105, 120), (140, 190), (2, 3), "strong", (0.2, 0.5),
                                         False),
    DiscourseState.RESTING: SpeechStyle((-15, -5), (50, 70), (80, 92), (35, 55), (0, 0), "none", (1.2, 3.0), True),
}

GESTURE_STYLES: dict[DiscourseState, GestureStyle] = {
    DiscourseState.CALM: GestureStyle(0.85, 0.2, 0.45, 0.25, (0.24, 0.34), (0.20, 0.45), 0.25, 0.04, 0.3),
    DiscourseState.EMPHATIC: GestureStyle(1.0, 0.5, 0.95, 0.25, (0.14, 0.20), (0.10, 0.25), 0.6, 0.10, 0.8),
    DiscourseState.RESTING: GestureStyle(0.0, 0.03, 0.25, 0.25, (0.28, 0.38), (0.3, 0.6), 0.0, 0.02, 0.0),
}


def sample_states(n: int, rng: np.random.Generator, transitions: np.ndarray = TRANSITIONS,
                  initial: np.ndarray = INITIAL) -> np.ndarray:
    """(n,) state indices of a Markov chain (the hidden discourse state of consecutive phrases)."""
    states = np.zeros(n, dtype=int)
    for i in range(n):
        p = initial if i == 0 else transitions[states[i - 1]]
        states[i] = int(rng.choice(len(p), p=p))
    return states


@dataclass(frozen=True)
class PhraseText:
    """One phrase as spoken: its text, the SSML espeak-ng reads, and the prosody settings used."""

    state: DiscourseState
    text: str
    ssml: str
    emphasised: tuple[str, ...]
    pitch_percent: float
    range_percent: float
    rate_percent: float
    volume_percent: float
    pause_after_s: float


def _signed(value: float) -> str:
    return f"{value:+.0f}%"


def build_ssml(words: Sequence[str], emphasised: Sequence[int], level: str, pitch: float, pitch_range: float,
               rate: float, volume: float) -> str:
    """``<speak><prosody ...>words with <emphasis level=...> around the chosen ones</prosody></speak>``."""
    chosen = set(emphasised)
    body = " ".join(
        f'<emphasis level="{level}">{escape(w)}</emphasis>' if i in chosen and level != "none" else escape(w)
        for i, w in enumerate(words)
    )
    return (f'<speak><prosody pitch="{_signed(pitch)}" range="{pitch_range:.0f}%" rate="{rate:.0f}%" '
            f'volume="{volume:.0f}%">{body}</prosody></speak>')


def content_word_indices(words: Sequence[str]) -> list[int]:
    """Indices of words that may carry emphasis (not function words, at least 3 letters)."""
    out = []
    for i, word in enumerate(words):
        bare = word.strip(".,;:!?\"'").lower()
        if len(bare) >= 3 and bare not in FUNCTION_WORDS:
            out.append(i)
    return out


def sample_phrase(state: DiscourseState, sentence: str, rng: np.random.Generator) -> PhraseText:
    """The text and SSML of one phrase in ``state`` (``sentence`` is used unless the state backchannels)."""
    style = SPEECH_STYLES[state]
    if style.backchannel:
        text = BACKCHANNELS[int(rng.integers(len(BACKCHANNELS)))]
    else:
        text = sentence
        if rng.random() < 0.3:
            opener = OPENERS[int(rng.integers(len(OPENERS)))]
            text = f"{opener} {text[0].lower()}{text[1:]}" if not text.startswith("I ") else f"{opener} {text}"
    words = text.split()
    candidates = content_word_indices(words)
    n_emph = min(int(rng.integers(style.emphasis_words[0], style.emphasis_words[1] + 1)), len(candidates))
    emphasised = sorted(int(i) for i in rng.choice(candidates, size=n_emph, replace=False)) if n_emph else []
    pitch, pitch_range, rate, volume = (float(rng.uniform(*r)) for r in (
        style.pitch_percent, style.range_percent, style.rate_percent, style.volume_percent))
    return PhraseText(
        state=state,
        text=text,
        ssml=build_ssml(words, emphasised, style.emphasis_level, pitch, pitch_range, rate, volume),
        emphasised=tuple(words[i] for i in emphasised),
        pitch_percent=round(pitch, 1),
        range_percent=round(pitch_range, 1),
        rate_percent=round(rate, 1),
        volume_percent=round(volume, 1),
        pause_after_s=float(rng.uniform(*style.pause_s)),
    )
