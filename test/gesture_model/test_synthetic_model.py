"""Pieces of the SYNTHETIC generator's model: the discourse chain, SSML, gesture units, trajectories."""

from __future__ import annotations

import numpy as np
import pytest

from gesture_model.synthetic.discourse import TRANSITIONS, build_ssml, content_word_indices, sample_states
from gesture_model.synthetic.gestures import RAISE, STROKE_UNDERSHOOT, Beat, schedule_hand
from gesture_motion.keyframes import MIN_JERK_PEAK, render_keyframes

REST = np.array([-1.4, 0.0, -0.1, 0.25, 0.0, 0.0, 0.0])
FAST = np.full(7, 100.0)  # velocity limits that never bind


def beat(apex: float, amplitude: float = 0.5) -> Beat:
    return Beat(apex, amplitude, 0.2, 0.3, "right", 0, 0.5, 0.05, "speech")


def test_markov_chain_follows_its_transition_matrix() -> None:
    states = sample_states(20000, np.random.default_rng(0))
    counts = np.zeros((3, 3))
    np.add.at(counts, (states[:-1], states[1:]), 1)
    np.testing.assert_allclose(counts / counts.sum(axis=1, keepdims=True), TRANSITIONS, atol=0.02)


def test_ssml_escapes_text_and_marks_emphasis() -> None:
    words = "Fish & chips <cost> more".split()
    ssml = build_ssml(words, [4], "strong", 20, 150, 110, 140)
    assert ssml == ('<speak><prosody pitch="+20%" range="150%" rate="110%" volume="140%">Fish &amp; chips '
                    '&lt;cost&gt; <emphasis level="strong">more</emphasis></prosody></speak>')
    assert content_word_indices("The budget is never on the table.".split()) == [1, 3, 6]


def test_gesture_unit_phases_and_too_close_beats() -> None:
    beats = [beat(2.0), beat(2.15), beat(3.0), beat(8.0)]
    keys, phases, kept = schedule_hand(beats, REST, "right", np.random.default_rng(0), FAST)
    # 2.15 s is dropped: its stroke would start 0.05 s after the previous apex
    assert [b.apex_s for b in kept] == [2.0, 3.0, 8.0]
    names = [p.phase for p in phases]
    # beats 2.0 and 3.0 share one unit; 8.0 is 4.7 s after the hold: retract and start a new unit
    assert names == ["preparation", "pre_stroke_hold", "stroke", "post_stroke_hold", "preparation", "stroke",
                     "post_stroke_hold", "retraction", "preparation", "pre_stroke_hold", "stroke", "post_stroke_hold",
                     "retraction"]
    strokes = [p for p in phases if p.phase == "stroke"]
    np.testing.assert_allclose([(p.start_s, p.end_s) for p in strokes], [(1.8, 2.0), (2.8, 3.0), (7.8, 8.0)])
    # the stroke travels (1 + undershoot) * amplitude * RAISE
    t = [k for k, _ in keys]
    pre, end = keys[t.index(1.8)][1], keys[t.index(2.0)][1]
    np.testing.assert_allclose(pre - end, (1 + STROKE_UNDERSHOOT) * 0.5 * RAISE)
    assert np.all(np.diff(t) > 0)
    np.testing.assert_allclose(keys[-1][1], REST)


def test_velocity_limits_drop_beats_that_cannot_be_reached() -> None:
    slow = np.full(7, 0.5)  # rad/s: the elbow cannot recoil 0.45 * 1.35 * 0.5 rad within 0.5 s
    _, _, kept = schedule_hand([beat(3.0), beat(3.7)], REST, "right", np.random.default_rng(0), slow)
    assert [b.apex_s for b in kept] == [3.0]


def test_minimum_jerk_interpolation() -> None:
    keys = [(1.0, np.zeros(7)), (2.0, np.ones(7))]
    times = np.array([0.0, 1.0, 1.5, 2.0, 3.0])
    poses = render_keyframes(keys, REST, times)
    np.testing.assert_allclose(poses[0], REST)  # before the first key: rest
    np.testing.assert_allclose(poses[[1, 2, 3, 4], 0], [0.0, 0.5, 1.0, 1.0])
    fine = np.linspace(1.0, 2.0, 10001)
    speed = np.diff(render_keyframes(keys, REST, fine)[:, 0]) / np.diff(fine)
    assert speed.max() == pytest.approx(MIN_JERK_PEAK, rel=1e-3)
    with pytest.raises(ValueError, match="key times must increase"):
        render_keyframes([(1.0, np.zeros(7)), (1.0, np.ones(7))], REST, times)
