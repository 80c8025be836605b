"""Emphasis onsets through the node's safe stream: the look-ahead already sent is planned again, so the arm
strokes right after the onset, and the limits hold across the re-plan. Strokes are timed on the arm joints.

ROS-free: the planner node calls :meth:`SafeStream.emphasis_onset` when an onset arrives and sends the chunk
at once; these tests drive the stream the same way with fixed onset times, on the character's own gesture
vocabulary (a 1-minute default library) and on small synthetic libraries.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import pytest

from gesture_motion.body_parts import joint_groups
from gesture_motion.limits import check_trajectory
from motion_planner import default_library
from motion_planner.joint_map import load_joint_map
from motion_planner.planner import AnimationStream, PlannerConfig
from motion_planner.segment_library import SegmentLibrary
from motion_planner.selection import joint_stroke_summary, stroke_offsets
from motion_planner.trajectory_stream import ExecutedTrajectory, SafeStream
from motion_planner.watchdog import SafetyMode

CHARACTER = load_joint_map("character")
DT = 0.01
ARM = [j for j, name in enumerate(CHARACTER.joint_names) if name in joint_groups(CHARACTER.joint_names)[0]]
#: onsets 1.5 s apart (beyond stroke_hold_s), each arriving between two stream ticks
ONSETS = tuple(1.004 + 1.5 * k for k in range(6))


def vocabulary() -> SegmentLibrary:
    return default_library.load_default_library(seed=3, minutes=1.0)


def stream_with_onsets(library: SegmentLibrary, quantile: float, replan: bool = True,
                       onsets: tuple[float, ...] = ONSETS, config: PlannerConfig | None = None,
                       ) -> tuple[SafeStream, np.ndarray, np.ndarray, list[tuple[float, float, float, Any]]]:
    """A SafeStream driven as the planner node drives it in real time (a chunk every 10 ms with a 0.1 s
    look-ahead, then the next period prepared), speech horizons at the library's ``quantile`` of every
    parameter, and ``onsets`` (default :data:`ONSETS`), each streamed at once; ``config``: the planner's
    (default: seed 0, no horizon emphasis). ``replan=False``: the onset changes only the points after the
    look-ahead (the stream before the re-plan). Returns the stream, what the receiver executes
    (times, positions) and per onset (onset, first time the receiver got from the chunk it caused, planned
    stroke time, the segment of that stroke)."""
    config = config or PlannerConfig(seed=0, emphasis_threshold=None)
    safe = SafeStream(lambda t, q: AnimationStream(library, CHARACTER, None, config, t, q), CHARACTER.limits, DT,
                      11, 0.0, CHARACTER.rest_pose)
    params = np.quantile(library.parameters, quantile, axis=0)
    safe.update_horizon(np.tile(params, (60, 1)), np.full((60, 5), 0.1), 0.0, 1 / 3)
    receiver = ExecutedTrajectory()
    pending, events = list(onsets), []
    now = 0.0
    while now < onsets[-1] + 1.0:
        now = round(now + DT, 9)
        if pending and pending[0] <= now:
            onset = pending.pop(0)
            if not replan:
                assert safe.stream.emphasis_onset()
                events.append((onset, np.nan, np.nan, None))
            else:
                assert safe.emphasis_onset(onset)
                chunk = safe.next_chunk(onset)
                assert chunk is not None
                receiver.merge(chunk.times, chunk.positions)
                struck = [s for s in safe.stream.planner.history if s.stroke_time is not None][-1]
                assert struck.stroke_time is not None
                events.append((onset, float(chunk.times[0]), struck.stroke_time, struck))
        chunk = safe.next_chunk(now)
        if chunk is not None:
            receiver.merge(chunk.times, chunk.positions)
        safe.prepare(now)
    times, positions = receiver.arrays()
    return safe, times, positions, events


def stroke_lags(library: SegmentLibrary, times: np.ndarray, positions: np.ndarray,
                windows: list[float]) -> list[float]:
    """Per onset: when the receiver's arm speed peaks from the onset to the end of its window (s after the
    onset), seconds after the onset."""
    speed = np.linalg.norm(np.diff(positions[:, ARM], axis=0), axis=1) / DT
    mid = times[1:]
    lags = []
    for onset, window in zip(ONSETS, windows, strict=True):
        inside = (mid >= onset) & (mid <= onset + window)
        lags.append(float(mid[inside][np.argmax(speed[inside])] - onset))
    return lags


@pytest.mark.parametrize("quantile", [0.3, 0.7])
def test_onset_strokes_peak_within_200_ms_and_keep_the_limits(quantile: float) -> None:
    library = vocabulary()
    safe, times, positions, events = stream_with_onsets(library, quantile)
    rise = safe.stream.config.stroke_rise_s
    for onset, first_sent, stroke, _ in events:
        # the chunk sent at the onset replaces the look-ahead from the next grid point on, and the stroke is
        # planned stroke_rise_s after the onset (not after the 0.1 s already sent)
        assert onset < first_sent <= onset + DT + 1e-9
        assert onset - DT - 1e-9 <= stroke <= onset + rise + 1e-9
    # what the arm is sent: one point per period, every limit kept across the re-plans
    assert np.allclose(np.diff(times), DT)
    assert safe.rejected_points == 0, safe.last_problems
    assert not check_trajectory(CHARACTER.limits, positions, DT, np.zeros(positions.shape[1]))
    # the arm's fastest moment from the onset to the end of its stroke's segment comes within 200 ms
    ends = [segment.end_time(library) - onset for onset, _, _, segment in events]
    lags = stroke_lags(library, times, positions, ends)
    assert all(0.0 <= lag <= 0.2 for lag in lags), (lags, ends)


def test_in_a_run_of_loud_syllables_no_beat_is_faster_than_the_last_and_each_is_followed_by_its_hold() -> None:
    library = vocabulary()
    runs = ((1.004, 1.404, 1.804), (4.004, 4.304, 4.704))  # loud syllables 0.3-0.4 s apart, twice
    calm = PlannerConfig(seed=0, emphasis_threshold=None, stroke_calm_floor=0.0)
    safe, _, _, events = stream_with_onsets(library, 0.7, onsets=runs[0] + runs[1], config=calm)
    after = safe.stream.config.stroke_after_s
    rank = safe.stream.planner.selector.stroke_speed_rank
    struck = [segment for _, _, _, segment in events]
    for run in (struck[:3], struck[3:]):  # each beat within stroke_hold_s of the last: no faster than it
        ranks = [float(rank[segment.index]) for segment in run]
        assert ranks == sorted(ranks, reverse=True), ranks
    for segment in struck:  # the stroke is not the end of its segment: its hold or retraction follows
        assert segment.start_time + segment.duration_s - segment.stroke_time >= after - 1e-9
    # the control: with the next beat free (the default floor) and no post-stroke rule, a later beat is faster
    free = PlannerConfig(seed=0, emphasis_threshold=None, stroke_after_s=0.0)
    _, _, _, events = stream_with_onsets(library, 0.7, onsets=runs[0] + runs[1], config=free)
    ranks = [float(rank[segment.index]) for _, _, _, segment in events]
    assert ranks[:3] != sorted(ranks[:3], reverse=True) or ranks[3:] != sorted(ranks[3:], reverse=True)


def test_without_the_replan_the_strokes_come_after_the_look_ahead() -> None:
    """The control: the same onsets acting only after the 0.1 s already sent are later."""
    library = vocabulary()
    late = []
    for quantile in (0.3, 0.7):
        _, times, positions, _ = stream_with_onsets(library, quantile, replan=False)
        late += stroke_lags(library, times, positions, [0.3] * len(ONSETS))
    assert np.median(late) > 0.15


def test_an_onset_before_the_first_chunk_or_in_a_stop_is_not_a_replan(make_library: Callable[..., SegmentLibrary],
                                                                      ) -> None:
    library = make_library(31, n_takes=3, amplitude=1.0)
    config = PlannerConfig(seed=0, emphasis_threshold=None)
    safe = SafeStream(lambda t, q: AnimationStream(library, CHARACTER, None, config, t, q), CHARACTER.limits, DT,
                      11, 0.0, CHARACTER.rest_pose)
    safe.update_horizon(np.tile(np.median(library.parameters, axis=0), (30, 1)), np.full((30, 5), 0.1), 0.0, 1 / 3)
    assert safe.emphasis_onset(0.0)  # nothing sent yet: planned from the next point, nothing replaced
    assert safe.chunks_sent == 0 and safe.planned_until == 0.0
    now = 0.0
    for _ in range(100):
        now = round(now + DT, 9)
        safe.next_chunk(now)
    safe.set_mode(SafetyMode.HOLD, now)
    assert not safe.emphasis_onset(now)  # held: no beat


def test_strokes_are_timed_on_the_arm_joints(make_library: Callable[..., SegmentLibrary]) -> None:
    """Each segment's stroke is where the speed of the robot's arm joints, as the stream maps the segment, peaks:
    the synthetic libraries' hands move independently of their joints, so the hands' peak is elsewhere."""
    library = make_library(31, n_takes=3, amplitude=1.0)
    stream = AnimationStream(library, CHARACTER, config=PlannerConfig(seed=0))
    selector = stream.planner.selector
    for index in range(library.n_segments):
        arm = stream.source_joint_positions(index)[:, ARM]
        speed = np.linalg.norm(np.diff(arm, axis=0), axis=1)
        width = round(0.05 / library.frame_time)
        smooth = np.convolve(speed, np.ones(min(width, len(speed))), mode="valid")
        assert abs(selector.stroke_offsets_s[index] - (np.argmax(smooth) + 1) * library.frame_time) \
            <= library.frame_time / 2 + 1e-9
    assert np.mean(np.abs(stroke_offsets(library) - selector.stroke_offsets_s) > 0.1) > 0.2


def test_joint_strokes_find_the_peak_and_name_a_bad_shape(make_library: Callable[..., SegmentLibrary]) -> None:
    library = make_library(32, n_takes=1, frames_per_take=120)
    frames = len(library.world_rotations)
    angles = np.zeros((frames, 2))
    for start, count in zip(library.frame_start, library.frame_count, strict=True):
        peak = count // 2  # a bump of the first joint centred on the segment's middle frame step
        steps = np.exp(-0.5 * ((np.arange(count - 1) - peak) / 1.5) ** 2)
        angles[start + 1 : start + count, 0] = np.cumsum(steps) * 0.01
    offsets, speeds = joint_stroke_summary(library, angles, smoothing_s=0.0)
    for i, count in enumerate(library.frame_count):
        assert offsets[i] == pytest.approx((count // 2 + 0.5) * library.frame_time)
        assert speeds[i] == pytest.approx(0.01 / library.frame_time)
    with pytest.raises(ValueError, match=rf"joint_positions: expected \({frames} frames"):
        joint_stroke_summary(library, angles[:-1])
    with pytest.raises(ValueError, match="strokes: expected"):
        AnimationStream(library, CHARACTER).planner.selector.use_strokes(offsets[:-1], speeds)
