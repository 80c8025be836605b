"""What the stream does with the speech: rest in silence, a stroke on an emphasis, no immediate repeats.

Fabricated horizons on small synthetic libraries (ROS-free); the planner node only passes the model's
``in_silence`` flag through.
"""

from __future__ import annotations

import numpy as np
import pytest

from motion_planner.joint_map import load_joint_map
from motion_planner.planner import AnimationStream, PlannerConfig
from motion_planner.segment_library import SegmentLibrary
from motion_planner.selection import Horizon, SegmentSelector

CHARACTER = load_joint_map("character")
PERIOD = 1 / 3


def lively_parameters(lib: SegmentLibrary) -> np.ndarray:
    """(5,) parameters of the library's fastest decile: a horizon of speech with energetic gestures."""
    fast = lib.parameters[:, 1] >= np.quantile(lib.parameters[:, 1], 0.9)
    return np.asarray(lib.parameters[fast].mean(axis=0))


def play(stream: AnimationStream, start: float, end: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Stream from ``start`` to ``end`` as the node does (a short look-ahead, then one tick on)."""
    times, positions, velocities = [], [], []
    now = start
    while now < end - 1e-9:
        t, q, v = stream.next_points(now, 10)
        times.append(t[0])
        positions.append(q[0])
        velocities.append(v[0])
        now = t[0] + stream.config.point_period
    return np.array(times), np.array(positions), np.array(velocities)


def speech_horizon(stream: AnimationStream, params: np.ndarray, at: float, in_silence: bool = False) -> None:
    stream.update_horizon(np.tile(params, (9, 1)), np.full((9, 5), 0.1), at, PERIOD, in_silence=in_silence)


def test_silence_brings_the_stream_to_rest_and_speech_starts_it_again(make_library) -> None:  # type: ignore[no-untyped-def]
    lib = make_library(21, amplitude=1.0)
    stream = AnimationStream(lib, CHARACTER, config=PlannerConfig(seed=0))
    lively = lively_parameters(lib)
    speech_horizon(stream, lively, 0.0)
    _, _, v_speech = play(stream, 0.0, 3.0)
    # the speaker stops: the model's horizon says in_silence (its prediction decays to calm parameters)
    speech_horizon(stream, lib.parameters.min(axis=0), 3.0, in_silence=True)
    t_quiet, q_quiet, v_quiet = play(stream, 3.0, 6.0)
    speed_speech = np.linalg.norm(v_speech[50:], axis=1).mean()
    settled = t_quiet >= 5.0  # 2 s after the silence began
    assert np.linalg.norm(v_quiet[settled], axis=1).max() < 0.05 * speed_speech
    assert np.abs(q_quiet[-1] - stream._rest_positions).max() < 1e-3  # at the rest pose
    # no joint ever moved toward rest faster than the silence speed (braking from the gesture aside)
    braked = t_quiet >= 3.5
    assert np.abs(v_quiet[braked]).max() <= stream.config.silence_rest_speed_rad_s + 1e-9
    # the next speech horizon starts a gesture within a selection lead
    speech_horizon(stream, lively, 6.0)
    t_again, _, v_again = play(stream, 6.0, 8.0)
    moving = t_again[np.linalg.norm(v_again, axis=1) > 0.2 * speed_speech]
    assert moving.size and moving[0] <= 6.0 + stream.config.selection_lead_s + 0.3
    assert np.linalg.norm(v_again, axis=1).mean() > 0.3 * speed_speech


def test_the_hold_brakes_and_stays_where_the_joints_stop(make_library) -> None:  # type: ignore[no-untyped-def]
    """A short pause is a held pose: braking from the gesture, no joint turns back toward the pose of the cut,
    and the joints are still until the settle begins."""
    lib = make_library(21, amplitude=1.0)
    config = PlannerConfig(seed=0)
    stream = AnimationStream(lib, CHARACTER, config=config)
    speech_horizon(stream, lively_parameters(lib), 0.0)
    play(stream, 0.0, 3.0)
    speech_horizon(stream, lib.parameters.min(axis=0), 3.0, in_silence=True)
    assert stream.planner.current is not None and stream.planner.current.cut_time is not None
    cut = stream.planner.current.cut_time  # after the points already planned (the look-ahead)
    t, _, v = play(stream, 3.0, cut + config.silence_hold_s + config.silence_settle_s)
    hold = (t > cut + 1e-9) & (t < cut + config.silence_hold_s)
    v_hold = v[hold]
    assert np.linalg.norm(v_hold[0]) > 0.1  # it was moving when the silence began
    # each joint's velocity keeps its sign and only shrinks: braking, never a swing back
    assert np.all(v_hold[1:] * v_hold[:-1] >= -1e-12)
    assert np.all(np.abs(v_hold[1:]) <= np.abs(v_hold[:-1]) + 1e-9)
    stopped = np.flatnonzero(np.all(v_hold == 0.0, axis=1))
    assert stopped.size and np.all(v_hold[stopped[0]:] == 0.0)  # then still until the settle
    assert np.linalg.norm(v[t > cut + config.silence_hold_s + 0.02], axis=1).max() > 0.01  # the settle moves


def test_without_the_silence_flag_the_stream_keeps_gesturing(make_library) -> None:  # type: ignore[no-untyped-def]
    """The control: the same calm horizon without in_silence is matched with segments, not rest."""
    lib = make_library(21, amplitude=1.0)
    stream = AnimationStream(lib, CHARACTER, config=PlannerConfig(seed=0))
    speech_horizon(stream, lively_parameters(lib), 0.0)
    play(stream, 0.0, 3.0)
    speech_horizon(stream, lib.parameters.min(axis=0), 3.0)
    t, _, v = play(stream, 3.0, 6.0)
    assert np.linalg.norm(v[t >= 4.5], axis=1).max() > 0.05


def calm_then_emphasis(lib: SegmentLibrary, threshold: float | None) -> tuple[AnimationStream, float, float]:
    """Calm horizons for 2 s, then one whose step at arrival predicts a much faster motion (a loud
    syllable). Returns the stream, the arrival time and the time of the first stroke after it (the start
    of the first segment chosen after the arrival plus that segment's stroke offset)."""
    stream = AnimationStream(lib, CHARACTER, config=PlannerConfig(seed=0, emphasis_threshold=threshold))
    calm = np.median(lib.parameters, axis=0)
    calm[1:] = np.quantile(lib.parameters[:, 1:], 0.2, axis=0)
    calm[0] = lib.parameters[:, 0].max()  # long segments: a stroke at the next segment end comes late
    stream.update_horizon(np.tile(calm, (30, 1)), np.full((30, 5), 0.1), 0.0, PERIOD)
    play(stream, 0.0, 2.0)
    arrival = stream._time  # the planner node updates at the end of what it has planned
    loud = calm.copy()
    loud[1:] = np.quantile(lib.parameters[:, 1:], 0.95, axis=0)
    means = np.tile(calm, (12, 1))
    means[6:] = loud  # the step heard now (from 2.0 s on) and what the model predicts after it
    stream.update_horizon(means, np.full((12, 5), 0.1), 0.0, PERIOD)
    play(stream, 2.0, 5.0)
    offsets = stream.planner.selector.stroke_offsets_s
    after = [s for s in stream.planner.history if s.start_time >= arrival - 1e-9]
    return stream, arrival, after[0].start_time + offsets[after[0].index]


@pytest.mark.parametrize("seed", [31, 32, 33])
def test_an_emphasis_gets_a_stroke_within_200_ms(make_library, seed: int) -> None:  # type: ignore[no-untyped-def]
    stream, arrival, stroke = calm_then_emphasis(make_library(seed, n_takes=3, amplitude=1.0), 0.5)
    assert stream.planner.strokes == 1
    assert arrival <= stroke <= arrival + stream.config.selection_lead_s + 0.2


def test_without_emphasis_the_stroke_waits_for_the_segment_end(make_library) -> None:  # type: ignore[no-untyped-def]
    """The report's planner (strokes at segment ends only) is late on the same input."""
    late = []
    for seed in (31, 32, 33):
        stream, arrival, stroke = calm_then_emphasis(make_library(seed, n_takes=3, amplitude=1.0), None)
        assert stream.planner.strokes == 0
        late.append(stroke - arrival)
    assert max(late) > 0.3


def test_selection_never_repeats_one_of_the_last_segments(make_library) -> None:  # type: ignore[no-untyped-def]
    lib = make_library(41, n_takes=3)
    selector = SegmentSelector(lib, recent_window=4)
    favourite = 5
    horizon = Horizon(np.tile(lib.parameters[favourite], (9, 1)), np.zeros((9, 5)), 0.0, PERIOD)
    assert selector.select(None, horizon, 0.0).index == favourite  # what the horizon asks for
    recent = [favourite, 7, 9, 11]
    chosen = selector.select(11, horizon, 0.0, recent=recent).index
    assert chosen not in recent
    # a near-copy of a recent segment pays the recency penalty: the cost rises where D is small
    total, _, _ = selector.costs(11, horizon, 0.0, recent=recent)
    plain, _, _ = SegmentSelector(lib, recent_window=0).costs(11, horizon, 0.0)
    extra = total - plain
    distance = selector.distance.distance_row(7)
    free = np.isfinite(extra)
    assert np.all(extra[free] >= -1e-6) and np.all(extra[recent] == np.inf)
    near = free & (distance < 0.5 * selector.distance.median_distance)
    if near.any():
        assert extra[near].min() > 0.4


def test_a_stream_never_plays_a_segment_again_within_its_window(make_library) -> None:  # type: ignore[no-untyped-def]
    lib = make_library(42, n_takes=3)
    stream = AnimationStream(lib, CHARACTER, config=PlannerConfig(seed=0))
    window = stream.config.recent_window
    # the same parameters for 20 s: without the recency term a greedy planner would loop on a few segments
    stream.update_horizon(np.tile(lib.parameters[3], (90, 1)), np.zeros((90, 5)), 0.0, PERIOD)
    play(stream, 0.0, 20.0)
    played = [s.index for s in stream.planner.history]
    assert len(played) > 20
    for k, index in enumerate(played):
        assert index not in played[max(0, k - window):k]
    assert len(set(played)) > window


def test_a_library_smaller_than_the_window_still_selects(make_library) -> None:  # type: ignore[no-untyped-def]
    lib = make_library(43, n_takes=1, frames_per_take=60)
    selector = SegmentSelector(lib, recent_window=4)
    horizon = Horizon(np.tile(lib.parameters[0], (9, 1)), np.zeros((9, 5)), 0.0, PERIOD)
    every = list(range(lib.n_segments))
    chosen = selector.select(every[-1], horizon, 0.0, recent=every)
    assert 0 <= chosen.index < lib.n_segments and np.isfinite(chosen.cost)


def test_a_replan_while_settling_continues_the_same_settle(make_library) -> None:  # type: ignore[no-untyped-def]
    """The closed loop re-plans from a measured pose that lags the plan: the settle keeps its deadline
    (no new hold), so the arm is at rest as soon as without the re-plan."""
    lib = make_library(21, amplitude=1.0)
    stream = AnimationStream(lib, CHARACTER, config=PlannerConfig(seed=0))
    speech_horizon(stream, lively_parameters(lib), 0.0)
    play(stream, 0.0, 3.0)
    speech_horizon(stream, lib.parameters.min(axis=0), 3.0, in_silence=True)
    t, q, _ = play(stream, 3.0, 4.0)  # hold, then the settle is under way
    lagging = q[-1] + 0.1 * (q[-1] - stream._rest_positions)  # the servo is behind the plan
    stream.restart(float(t[-1]), lagging)
    t_after, q_after, v_after = play(stream, float(t[-1]) + 0.01, 6.0)
    c = stream.config
    deadline = 3.0 + c.silence_hold_s + c.silence_settle_s
    at_rest = t_after >= deadline + 0.2
    assert np.abs(q_after[at_rest] - stream._rest_positions).max() < 1e-3
    assert np.abs(v_after[at_rest]).max() < 1e-6
    assert np.abs(q_after[0] - lagging).max() < 0.1  # it went on from the measured pose, without a jump


def onset_during_calm_speech(lib: SegmentLibrary, onset: bool) -> tuple[AnimationStream, float, np.ndarray,
                                                                        np.ndarray]:
    """Calm speech horizons for 2 s, then (when ``onset``) an emphasis onset: (stream, onset time, times and
    planned joint speeds from the onset on)."""
    stream = AnimationStream(lib, CHARACTER, config=PlannerConfig(seed=0, emphasis_threshold=None))
    calm = np.median(lib.parameters, axis=0)
    calm[0] = lib.parameters[:, 0].max()  # long segments: without the onset nothing new starts soon
    stream.update_horizon(np.tile(calm, (30, 1)), np.full((30, 5), 0.1), 0.0, PERIOD)
    play(stream, 0.0, 2.0)
    at = stream._time  # the node applies it at the end of what it has planned
    if onset:
        assert stream.emphasis_onset()
    t, _, v = play(stream, 2.0, 3.5)
    return stream, at, t, np.linalg.norm(v, axis=1)


@pytest.mark.parametrize("seed", [31, 32, 33])
def test_an_emphasis_onset_starts_a_stroke_at_once(make_library, seed: int) -> None:  # type: ignore[no-untyped-def]
    """The segment playing is cut at the onset and the next is entered just before its stroke: the stroke (its
    arm joints' speed peak) comes stroke_rise_s after the onset, faster than the strokes of segments chosen in
    the next stroke_hold_s (the beat stands out)."""
    lib = make_library(seed, n_takes=3, amplitude=1.0)
    stream, at, _, _ = onset_during_calm_speech(lib, onset=True)
    struck = [s for s in stream.planner.history if s.start_time <= at + 1e-9 and s.stroke_time is not None]
    assert len(struck) == 1 and stream.planner.strokes == 1
    segment = struck[0]
    assert at - 1e-9 <= segment.stroke_time <= at + stream.config.stroke_rise_s + 1e-9
    offsets = stream.planner.selector.stroke_offsets_s
    assert segment.stroke_time == pytest.approx(segment.start_time + offsets[segment.index])
    played = stream.planner.history
    position = next(k for k, s in enumerate(played) if s is segment)
    assert position > 0 and played[position - 1].end_time(lib) == pytest.approx(at)  # cut at the onset
    rank = stream.planner.selector.stroke_speed_rank
    after = [s for s in stream.planner.history
             if segment.stroke_time < s.start_time < segment.stroke_time + stream.config.stroke_hold_s]
    assert all(rank[s.index] <= rank[segment.index] for s in after)


def test_an_onset_is_ignored_until_its_stroke_has_come_and_ends_a_silence(make_library) -> None:  # type: ignore[no-untyped-def]
    """A second onset before the first one's stroke is ignored. An onset while the horizon says silence is the
    voice coming back before the model's next horizon: it gets its stroke, chosen with the last speech horizon,
    and the next silent horizon lets that stroke come before the rest."""
    lib = make_library(31, n_takes=3, amplitude=1.0)
    stream = AnimationStream(lib, CHARACTER, config=PlannerConfig(seed=0, stroke_rise_s=0.3))
    speech_horizon(stream, lively_parameters(lib), 0.0)
    play(stream, 0.0, 1.0)
    assert stream.emphasis_onset()
    assert not stream.emphasis_onset()  # the first onset's stroke is still to come
    play(stream, 1.0, 1.5)
    assert stream.emphasis_onset()
    play(stream, 1.5, 2.0)
    speech_horizon(stream, lib.parameters.min(axis=0), 2.0, in_silence=True)
    play(stream, 2.0, 3.0)
    assert stream.planner.current is None  # resting
    speech = stream.planner.horizon
    assert stream.emphasis_onset(3.0) and not stream.planner.silent  # re-planned from 3.0 s
    assert stream.planner.horizon is not speech  # the stroke is chosen with the lively horizon of 0.0 s
    assert stream.planner.strokes == 3
    stream.next_points(3.0, 2)
    struck = stream.planner.current
    assert struck is not None and struck.stroke_time is not None and struck.stroke_time > stream._time
    speech_horizon(stream, lib.parameters.min(axis=0), 3.0, in_silence=True)
    assert struck.end_time(lib) == pytest.approx(struck.stroke_time)  # cut at its stroke, not before it


def test_a_stroke_costs_less_the_faster_it_is_and_is_the_fastest_around_it(make_library) -> None:  # type: ignore[no-untyped-def]
    lib = make_library(41, n_takes=3)
    selector = SegmentSelector(lib)
    horizon = Horizon(np.tile(np.median(lib.parameters, axis=0), (9, 1)), np.zeros((9, 5)), 0.0, PERIOD)
    plain, _, _ = selector.costs(None, horizon, 0.0)
    stroke, _, _ = selector.costs(None, horizon, 0.0, stroke_at=0.1, stroke_entry_s=0.1)
    extra = stroke - plain  # entered 0.1 s before their stroke, none is late: only the speed term remains
    rank = selector.stroke_speed_rank
    assert np.allclose(extra, (1 - rank) ** 2)
    # in the hold after a beat the faster strokes pay stroke_weight
    middle = int(np.argsort(rank)[len(rank) // 2])
    held, _, _ = selector.costs(None, horizon, 0.0, calmer_than=middle)
    faster = rank > rank[middle]
    assert np.allclose((held - plain)[faster], 1.0) and np.allclose((held - plain)[~faster], 0.0)
    # the next beat in that hold: the faster strokes are out, down to the floor (a run keeps beating)
    beat, _, _ = selector.costs(None, horizon, 0.0, stroke_at=0.1, stroke_entry_s=0.1, calmer_than=middle)
    assert np.isinf(beat[faster]).all() and np.allclose(beat[~faster], stroke[~faster])
    weakest = int(np.argmin(rank))
    floored, _, _ = selector.costs(None, horizon, 0.0, stroke_at=0.1, stroke_entry_s=0.1, calmer_than=weakest,
                                   calm_floor=0.5)
    assert np.isinf(floored[rank > 0.5]).all() and np.allclose(floored[rank <= 0.5], stroke[rank <= 0.5])
    free, _, _ = selector.costs(None, horizon, 0.0, stroke_at=0.1, stroke_entry_s=0.1, calmer_than=weakest,
                                calm_floor=1.0)
    assert np.allclose(free, stroke)
    # a beat keeps some of its segment after its stroke: the others are out, unless none would remain
    left = lib.duration_s - selector.stroke_offsets_s
    cut = float(np.median(left))
    after, _, _ = selector.costs(None, horizon, 0.0, stroke_at=0.1, stroke_entry_s=0.1, stroke_after_s=cut)
    assert np.isinf(after[left < cut]).all() and np.allclose(after[left >= cut], stroke[left >= cut])
    everything, _, _ = selector.costs(None, horizon, 0.0, stroke_at=0.1, stroke_entry_s=0.1,
                                      stroke_after_s=float(left.max()) + 1.0)
    assert np.allclose(everything, stroke)
