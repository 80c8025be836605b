"""Syllable segmentation (section 4.2) on synthetic intensity curves and voiced bursts."""

from __future__ import annotations

import numpy as np

from prosody_audio.config import ProsodyConfig
from prosody_audio.stream import analyze
from prosody_audio.syllables import ProgressiveSegmenter, SyllableSpan, segment_offline


def bursts(centres_s: list[float], fs: int = 16000, seconds: float = 1.5, width_s: float = 0.12,
           f0: float = 140.0) -> np.ndarray:
    """Harmonic tone bursts with smooth (Hann) envelopes, separated by silence."""
    t = np.arange(round(seconds * fs)) / fs
    env = np.zeros_like(t)
    for c in centres_s:
        inside = np.abs(t - c) < width_s / 2
        env[inside] += 0.5 + 0.5 * np.cos(2 * np.pi * (t[inside] - c) / width_s)
    carrier = sum(np.sin(2 * np.pi * f0 * h * t) / h for h in range(1, 6))
    return 0.3 * env * carrier


def online_spans(intensity: np.ndarray, voiced: np.ndarray, config: ProsodyConfig) -> list[SyllableSpan]:
    spans: list[SyllableSpan] = []
    seg = ProgressiveSegmenter(config, spans.append)
    for level, v in zip(intensity.tolist(), voiced.tolist(), strict=True):
        seg.push_frame(level, v)
    seg.finish()
    return spans


def test_three_bursts_give_three_syllables_with_peaks_at_the_burst_centres() -> None:
    result = analyze(bursts([0.3, 0.7, 1.1]), 16000)
    assert len(result.syllables) == 3
    np.testing.assert_allclose([s.peak_s for s in result.syllables], [0.3, 0.7, 1.1], atol=0.015)
    for syl, centre in zip(result.syllables, [0.3, 0.7, 1.1], strict=True):
        assert syl.start_s < centre < syl.end_s
        assert syl.voiced_fraction > 0.9
        assert abs(syl.mean_f0_hz - 140.0) < 1.0


def test_silence_and_noise_give_no_syllables() -> None:
    assert analyze(np.zeros(16000), 16000).syllables == []
    rng = np.random.default_rng(0)
    assert len(analyze(0.2 * rng.standard_normal(16000), 16000).syllables) <= 1


def test_a_dip_inside_a_voiced_stretch_splits_it_at_the_lowest_trough() -> None:
    config = ProsodyConfig()
    t = np.arange(60)
    level = 70 - 8 * np.exp(-0.5 * ((t - 30) / 3.0) ** 2)  # flat, with a 8 dB dip at frame 30
    level[:5] = level[55:] = -300  # silence around
    voiced = level > 0
    level[15] += 1.0  # peaks to either side
    level[45] += 1.0
    spans = segment_offline(level, voiced, config)
    assert [(s.start, s.end) for s in spans] == [(5, 30), (30, 55)]
    assert [s.peak for s in spans] == [15, 45]
    assert [(s.start_at_trough, s.end_at_trough) for s in spans] == [(False, True), (True, False)]
    assert online_spans(level, voiced, config) == spans


def test_shallow_ripple_does_not_split_a_syllable() -> None:
    config = ProsodyConfig(min_peak_prominence_db=2.0)
    t = np.arange(40)
    level = 70 + 0.8 * np.sin(2 * np.pi * t / 12)  # ripples of 1.6 dB peak to trough
    voiced = np.ones(40, dtype=bool)
    assert len(segment_offline(level, voiced, config)) == 1
    assert len(online_spans(level, voiced, config)) == 1


def test_unvoiced_gap_is_a_boundary_and_short_blips_are_dropped() -> None:
    config = ProsodyConfig(min_syllable_s=0.03)
    level = np.full(50, 70.0)
    voiced = np.ones(50, dtype=bool)
    voiced[20:25] = False  # unvoiced consonant
    voiced[40:48] = False
    voiced[48:] = True  # 2-frame voiced blip at the end: shorter than 30 ms
    spans = segment_offline(level, voiced, config)
    assert [(s.start, s.end) for s in spans] == [(0, 20), (25, 40)]
    assert [(s.start, s.end) for s in online_spans(level, voiced, config)] == [(0, 20), (25, 40)]


def test_online_decides_a_trough_without_waiting_for_the_next_peak() -> None:
    config = ProsodyConfig(peak_window_s=0.05, min_peak_prominence_db=2.0)
    level = np.concatenate((np.linspace(60, 75, 10), np.linspace(75, 60, 10), np.linspace(60, 80, 20)))
    decided_at: list[int] = []
    frame = [0]
    seg = ProgressiveSegmenter(config, lambda span: decided_at.append(frame[0]))
    for k, v in enumerate(level.tolist()):
        frame[0] = k
        seg.push_frame(v, True)
    assert len(decided_at) == 1
    # trough at frame 19 (60 dB); 2 dB above it is reached at frame 22, long before the peak at frame 39
    assert decided_at[0] <= 23


def _decision_frames(level: np.ndarray, voiced: np.ndarray, config: ProsodyConfig,
                     unvoiced_known_early: bool = False) -> list[tuple[int, SyllableSpan]]:
    """(index of the last frame pushed when emitted, span) for each syllable; with unvoiced_known_early,
    end_before announces each unvoiced frame before it is pushed, as the stream does when voicing comes
    before intensity."""
    out: list[tuple[int, SyllableSpan]] = []
    frame = [-1]
    seg = ProgressiveSegmenter(config, lambda span: out.append((frame[0], span)))
    for k, (v, is_voiced) in enumerate(zip(level.tolist(), voiced.tolist(), strict=True)):
        if unvoiced_known_early and not is_voiced:
            seg.end_before(k)
        frame[0] = k
        seg.push_frame(v, is_voiced)
    seg.finish()
    return out


def test_end_before_emits_the_same_syllables_one_frame_sooner() -> None:
    config = ProsodyConfig()
    # stretches ending less than min_peak_prominence_db below their peaks: no trough the next frame could
    # close the syllable at (that case waits for the frame's levels, see the test below)
    level = np.concatenate((np.linspace(60, 75, 10), np.linspace(75, 74, 10), np.full(5, 40.0),
                            np.linspace(60, 72, 8), np.linspace(72, 71, 8), np.full(5, 40.0)))
    voiced = level > 50
    late = _decision_frames(level, voiced, config)
    early = _decision_frames(level, voiced, config, unvoiced_known_early=True)
    assert [span for _, span in early] == [span for _, span in late] and len(late) == 2
    # announced before frame 20 (the first unvoiced one) is pushed: the last frame pushed is 19
    assert [k for k, _ in early] == [19, 40]
    assert [k for k, _ in late] == [20, 41]


def test_after_a_deep_trough_a_small_rise_closes_the_syllable() -> None:
    # a 12 dB deep trough at frame 19, then a slow rise of 0.6 dB per frame to the next peak
    level = np.concatenate((np.linspace(60, 75, 10), np.linspace(75, 63, 10), 63 + 0.6 * np.arange(1, 21)))
    voiced = np.ones(level.size, dtype=bool)
    small = _decision_frames(level, voiced, ProsodyConfig(deep_trough_db=6.0, deep_trough_rise_db=0.5))
    full = _decision_frames(level, voiced, ProsodyConfig(deep_trough_db=6.0, deep_trough_rise_db=2.0))
    assert small[0][1].end == full[0][1].end == 19 and len(small) == len(full) == 2
    assert small[0][0] == 20  # 0.6 dB above the trough, one frame after it
    assert full[0][0] == 23  # 2 dB above it needs four frames
    # a shallow trough (below deep_trough_db) needs a rise of shallow_trough_rise_db (1 dB: two frames here)
    shallow = np.concatenate((np.linspace(60, 75, 10), np.linspace(75, 71, 10), 71 + 0.6 * np.arange(1, 21)))
    assert _decision_frames(shallow, voiced, ProsodyConfig())[0][0] == 21
    assert _decision_frames(shallow, voiced, ProsodyConfig(shallow_trough_rise_db=2.0))[0][0] == 23


def test_a_shallow_dip_splits_only_a_syllable_long_enough_for_two() -> None:
    config = ProsodyConfig()  # shallow: less than deep_trough_db (8 dB) below the peak
    def curve(trough_at: int, length: int) -> np.ndarray:
        t = np.arange(length)
        return 70 - 4 * np.exp(-0.5 * ((t - trough_at) / 2.0) ** 2) + 0.02 * np.abs(t - trough_at)

    long_left = curve(12, 30)  # 4 dB dip 120 ms into the stretch
    short_left = curve(6, 30)  # the same dip 60 ms in: shorter than shallow_trough_min_syllable_s
    voiced = np.ones(30, dtype=bool)
    assert [(s.start, s.end) for s in segment_offline(long_left, voiced, config)] == [(0, 12), (12, 30)]
    assert [(s.start, s.end) for s in segment_offline(short_left, voiced, config)] == [(0, 30)]
    deep = 70 - 12 * np.exp(-0.5 * ((np.arange(30) - 6) / 2.0) ** 2)  # a deep dip splits even there
    assert [(s.start, s.end) for s in segment_offline(deep, voiced, config)] == [(0, 6), (6, 30)]


def test_close_early_emits_the_same_syllables_sooner_and_only_when_the_bounds_prove_it() -> None:
    config = ProsodyConfig()
    # two syllables split by a 12 dB trough at frame 19, a third after a shallow dip
    level = np.concatenate((np.linspace(60, 75, 10), np.linspace(75, 63, 10), np.linspace(65, 76, 10),
                            np.linspace(76, 71, 8), np.linspace(73, 78, 10), np.full(5, 40.0)))
    voiced = level > 50
    late = _decision_frames(level, voiced, config)

    def with_bounds(margin_db: float) -> list[tuple[int, SyllableSpan]]:
        out: list[tuple[int, SyllableSpan]] = []
        frame = [-1]
        seg = ProgressiveSegmenter(config, lambda span: out.append((frame[0], span)))
        for k, (v, is_voiced) in enumerate(zip(level.tolist(), voiced.tolist(), strict=True)):
            if is_voiced and seg.awaits_rise:  # before frame k is pushed, bounds margin_db below its values
                seg.close_early(k, v - margin_db, v - margin_db)
            frame[0] = k
            seg.push_frame(v, is_voiced)
        seg.finish()
        return out

    tight, loose = with_bounds(0.1), with_bounds(30.0)
    assert [s for _, s in tight] == [s for _, s in late] == [s for _, s in loose]
    assert sum(s.end_at_trough for _, s in late) == 2
    # bounds 0.1 dB below the values prove both rises a frame before those frames are pushed
    assert [k for k, _ in tight] == [k - 1 if s.end_at_trough else k for k, s in late]
    assert [k for k, _ in loose] == [k for k, _ in late]  # bounds far too low prove nothing


def test_the_rise_after_a_trough_needs_the_next_frames_levels_not_its_voicing() -> None:
    config = ProsodyConfig()
    # a syllable declining to a 12 dB trough at frame 19, then a loud unvoiced frame (a fricative: the
    # pre-emphasised curve rises) and silence
    level = np.concatenate((np.linspace(60, 75, 10), np.linspace(75, 63, 10), [66.0], np.full(5, 40.0)))
    voiced = np.arange(level.size) < 20
    offline = segment_offline(level, voiced, config)
    # the syllable ends at the trough, and the one frame from it to the unvoiced frame is a dropped fragment
    assert [(s.start, s.end, s.end_at_trough) for s in offline] == [(0, 19, True)]
    late = _decision_frames(level, voiced, config)
    announced = _decision_frames(level, voiced, config, unvoiced_known_early=True)
    # knowing frame 20 unvoiced does not end the stretch there: its levels may still prove the rise
    assert [s for _, s in announced] == [s for _, s in late] == offline
    assert [k for k, _ in announced] == [20]
    # bounds of frame 20's levels prove the rise before its voicing is known: emitted once, a frame sooner
    out: list[tuple[int, SyllableSpan]] = []
    frame = [-1]
    seg = ProgressiveSegmenter(config, lambda span: out.append((frame[0], span)))
    for k, (v, is_voiced) in enumerate(zip(level.tolist(), voiced.tolist(), strict=True)):
        if seg.awaits_rise:
            seg.close_early(k, v - 0.1, v - 0.1)
        if not is_voiced:  # its voicing becomes known after its levels proved the rise
            seg.end_before(k)
        frame[0] = k
        seg.push_frame(v, is_voiced)
    seg.finish()
    assert out == [(19, offline[0])]
    # a quiet unvoiced frame (no rise) ends the stretch at the voicing transition, as before
    quiet = level.copy()
    quiet[20] = 40.0
    assert [(s.start, s.end, s.end_at_trough) for s in segment_offline(quiet, voiced, config)] == [(0, 20, False)]


def test_a_loud_unvoiced_frame_not_below_a_trough_ends_the_syllable_there_whatever_its_rise() -> None:
    config = ProsodyConfig()
    # a long syllable dipping 4 dB (a shallow trough, at frame 24), then one frame 0.3 dB above the trough
    # (less than shallow_trough_rise_db), then a loud unvoiced frame only 0.2 dB above it, then silence
    level = np.concatenate((np.linspace(60, 75, 10), np.full(10, 75.0), np.linspace(74, 71, 5), [71.3, 71.2],
                            np.full(5, 40.0)))
    voiced = np.arange(level.size) < 26
    spans = segment_offline(level, voiced, config)
    # no further peak can follow in this stretch: the syllable ends at the trough, [24, 26) is a fragment
    assert [(s.start, s.end, s.end_at_trough) for s in spans] == [(0, 24, True)]
    assert online_spans(level, voiced, config) == spans
    # an unvoiced frame below the trough: the curve is still falling, the stretch ends at the transition
    falling = level.copy()
    falling[26] = 70.5
    spans = segment_offline(falling, voiced, config)
    assert [(s.start, s.end, s.end_at_trough) for s in spans] == [(0, 26, False)]
    assert online_spans(falling, voiced, config) == spans
    # a rest long enough for a syllable (4 frames after the trough, rising less than shallow_trough_rise_db):
    # it has no peak of its own, so the stretch stays one syllable, ending at the transition
    long_rest = np.concatenate((np.linspace(60, 75, 10), np.full(10, 75.0), np.linspace(74, 71, 5),
                                [71.3, 71.4, 71.5, 71.6, 71.7], np.full(5, 40.0)))
    long_voiced = np.arange(long_rest.size) < 29
    spans = segment_offline(long_rest, long_voiced, config)
    assert [(s.start, s.end, s.end_at_trough) for s in spans] == [(0, 29, False)]
    assert online_spans(long_rest, long_voiced, config) == spans
    # a dip too shallow to split (1.5 dB < min_peak_prominence_db) never ends the syllable at its trough
    shallow = np.concatenate((np.linspace(60, 75, 10), np.full(10, 75.0), np.linspace(74.5, 73.5, 5),
                              [73.8, 73.7], np.full(5, 40.0)))
    spans = segment_offline(shallow, voiced, config)
    assert [(s.start, s.end, s.end_at_trough) for s in spans] == [(0, 26, False)]
    assert online_spans(shallow, voiced, config) == spans


def _emitted_with_pending(level: np.ndarray, voiced: np.ndarray, config: ProsodyConfig, known_after: int
                          ) -> list[tuple[int, SyllableSpan]]:
    """As the stream: frame k's levels are final once frame k is reached, its voicing only `known_after`
    frames later; before each step close_early sees the frames whose voicing is pending (exact levels) and
    a bound 0.1 dB below the levels of the next one.  (frames reached when emitted, span) per syllable."""
    out: list[tuple[int, SyllableSpan]] = []
    reached = [-1]
    seg = ProgressiveSegmenter(config, lambda span: out.append((reached[0], span)))
    fed = 0
    values, voicing = level.tolist(), voiced.tolist()
    for k in range(len(values) + known_after):
        reached[0] = k
        while fed < len(values) and fed <= k - known_after:  # voicing known: feed the frame
            seg.push_frame(values[fed], voicing[fed])
            fed += 1
        if seg.awaits_rise and k < len(values):
            seg.close_early(k, values[k] - 0.1, values[k] - 0.1, [(v, v) for v in values[fed:k]])
    seg.finish()
    return out


def test_close_early_does_not_wait_for_the_voicing_of_the_frames_after_the_trough() -> None:
    config = ProsodyConfig()
    # a shallow trough at frame 24; the next frame barely rises (0.2 dB), the one after by 1.5 dB
    level = np.concatenate((np.linspace(60, 75, 10), np.full(10, 75.0), np.linspace(74, 71, 5),
                            [71.2, 72.5, 74.0, 75.0, 75.5], np.linspace(75, 60, 6), np.full(5, 40.0)))
    for voiced_after in (True, False):  # the frame after the trough voiced, or the start of a fricative
        voiced = level > 50
        voiced[25] = voiced_after
        offline = segment_offline(level, voiced, config)
        assert offline[0] == SyllableSpan(0, 24, 19, False, True)
        assert _decision_frames(level, voiced, config)[0] == (26 if voiced_after else 25, offline[0])
        for known_after, emitted_at in ((1, 26), (2, 26), (3, 27)):
            emitted = _emitted_with_pending(level, voiced, config, known_after)
            assert [span for _, span in emitted] == offline
            # emitted when frame 26's bound proves the rise, whatever the voicing of frame 25 turns out; the
            # trough's own voicing must be known (frame 24: known at frame 27 when voicing comes 3 late)
            assert emitted[0] == (emitted_at, offline[0])


def test_close_early_waits_when_a_pending_frame_could_move_the_trough_or_end_the_stretch() -> None:
    config = ProsodyConfig()
    base = np.concatenate((np.linspace(60, 75, 10), np.full(10, 75.0), np.linspace(74, 71, 5),
                           [71.2, 72.5, 74.0, 75.0, 75.5], np.linspace(75, 60, 6), np.full(5, 40.0)))
    lower = base.copy()
    lower[25] = 70.8  # below the trough: voiced, it is the new trough (the boundary moves)
    quiet = base.copy()
    quiet[25] = 40.0  # silence: the stretch ends at a transition
    for level in (lower, quiet):
        for voiced_after in (True, False):
            voiced = level > 50
            voiced[25] = voiced_after and level[25] > 50
            offline = segment_offline(level, voiced, config)
            emitted = _emitted_with_pending(level, voiced, config, known_after=3)
            assert [span for _, span in emitted] == offline
            # frame 25's voicing decides the first syllable: nothing is emitted before it is known (frame 28)
            assert emitted[0][0] >= 28
    # a slow rise: the frame proving it comes 5 frames after the trough, and an unvoiced frame among the
    # ones before it would end the stretch at a transition (a syllable-long rest): their voicing decides
    slow = np.concatenate((np.linspace(60, 75, 10), np.full(10, 75.0), np.linspace(74, 71, 5),
                           [71.2, 71.4, 71.6, 71.8, 72.5, 74.0, 75.0], np.linspace(75, 60, 6), np.full(5, 40.0)))
    for unvoiced_at in (None, 28):
        voiced = slow > 50
        if unvoiced_at is not None:
            voiced[unvoiced_at] = False
        offline = segment_offline(slow, voiced, config)
        emitted = _emitted_with_pending(slow, voiced, config, known_after=3)
        assert [span for _, span in emitted] == offline
        assert offline[0].end_at_trough == (unvoiced_at is None)
        assert emitted[0][0] >= 31  # not before frame 28's voicing is known
