"""The behaviour metrics on fabricated speech and motion whose answer is known: each metric must pass on a
stream built to meet it and fail on one built to miss it.

Speech: tone bursts (one per 0.25 s "syllable", each with its own loudness) in three phrases separated by
1.5 s pauses, then 2.5 s of silence. Motion: the character's joints on the same time axis at 100 Hz, built
from key poses joined by minimum-jerk moves (one stroke per syllable, optionally delayed).
"""

from __future__ import annotations

import itertools
from collections.abc import Callable

import numpy as np
import pytest

from gesture_bag.behaviour import (
    Floors,
    MotionStream,
    arm_speed,
    chance_times,
    evaluate_behaviour,
    grouped_stroke_timing,
    joint_groups,
    segment_speech,
    shifted_stroke_timing,
    stress_groups,
    stressed_syllables,
    stroke_timing,
)
from gesture_motion.character import default_limits_path, default_urdf_path, load_rest_pose
from gesture_motion.joint_limits import load_joint_limits

RATE = 16000
PHRASES = ((0.5, 3.5), (5.0, 8.0), (9.5, 12.5))
DURATION_S = 15.0
SYLLABLE_S = 0.25
STEP_S = 0.01

NAMES = load_joint_limits(default_urdf_path(), default_limits_path()).names
ARM, AXIAL = joint_groups(NAMES)
REST_POSE = load_rest_pose()
REST = np.array([REST_POSE[n] for n in NAMES])
ARM_COLS = [NAMES.index(n) for n in ARM]
AXIAL_COLS = [NAMES.index(n) for n in AXIAL]


def syllables(seed: int = 0) -> list[tuple[float, float, float]]:
    """(start s, length s, loudness 0.2-1) of every syllable: 0.18-0.32 s long, back to back in each phrase."""
    rng = np.random.default_rng(seed)
    out = []
    for start, end in PHRASES:
        t = start
        while t < end - 0.15:
            length = min(float(rng.uniform(0.18, 0.32)), end - t)
            out.append((t, length, float(rng.uniform(0.2, 1.0))))
            t += length
    return out


def speech_audio(seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed + 100)
    t = np.arange(round(DURATION_S * RATE)) / RATE
    audio = 1e-4 * rng.standard_normal(t.size)  # a noise floor, as in a recording
    for start, length, loudness in syllables(seed):
        i, burst_n = round(start * RATE), round(0.8 * length * RATE)
        tt = t[i:i + burst_n]
        voice = sum(np.sin(2 * np.pi * 140 * k * tt) / k for k in range(1, 6))
        audio[i:i + burst_n] += 0.3 * loudness * np.hanning(burst_n) * voice
    return audio


def min_jerk(keys: list[tuple[float, np.ndarray]]) -> MotionStream:
    """Poses joined by minimum-jerk moves: key (t_i, pose_i) -> (t_{i+1}, pose_{i+1}); held after the last."""
    times = np.arange(round(DURATION_S / STEP_S) + 1) * STEP_S
    positions = np.tile(keys[0][1], (times.size, 1))
    for (t0, p0), (t1, p1) in itertools.pairwise(keys):
        inside = (times >= t0) & (times < t1)
        tau = (times[inside] - t0) / (t1 - t0)
        positions[inside] = p0 + (p1 - p0) * (10 * tau**3 - 15 * tau**4 + 6 * tau**5)[:, None]
        positions[times >= t1] = p1
    return MotionStream(times, NAMES, positions, np.gradient(positions, STEP_S, axis=0))


Target = Callable[[int, float], np.ndarray]


def random_targets(seed: int = 1, torso: bool = True) -> Target:
    """A new pose for every stroke: arm joints up to 0.8 rad from rest (scaled by loudness), torso up to 0.4."""
    rng = np.random.default_rng(seed)

    def target(k: int, loudness: float) -> np.ndarray:
        pose = REST.copy()
        pose[ARM_COLS] += loudness * rng.uniform(-0.8, 0.8, len(ARM_COLS))
        if torso:
            pose[AXIAL_COLS] += loudness * rng.uniform(-0.4, 0.4, len(AXIAL_COLS))
        return pose

    return target


def alternating_targets(k: int, loudness: float) -> np.ndarray:
    """The same two poses in turn (the metronome of the issue)."""
    pose = REST.copy()
    pose[ARM_COLS] += 0.6 if k % 2 else -0.6
    pose[AXIAL_COLS] += 0.3 if k % 2 else -0.3
    return pose


def stroke_motion(target: Target | None = None, lag_s: float = 0.2, rest_in_pauses: bool = True,
                  end: str = "rest", seed: int = 0) -> MotionStream:
    """One stroke per syllable (moving for 60 % of it, then holding), ``lag_s`` after the syllable starts.

    rest_in_pauses: back to rest in the first 0.25 s of a pause and still, else strokes go on through pauses
    at the same rate. end: "rest" (back to rest 0.4 s after speech), "moving" (strokes to the end of the
    stream) or "held" (stays in the last stroke's pose). target: the pose of stroke k (default: random_targets()).
    """
    target = target if target is not None else random_targets()
    keys: list[tuple[float, np.ndarray]] = [(0.0, REST.copy())]
    syl = syllables(seed)
    rng = np.random.default_rng(seed + 7)
    starts = [s for s, _, _ in syl]
    k = 0
    for index, (start, length, loudness) in enumerate(syl):
        keys.append((start + lag_s, keys[-1][1]))
        keys.append((start + lag_s + 0.6 * length, target(k, loudness)))
        k += 1
        nxt = starts[index + 1] if index + 1 < len(starts) else None
        gap_start = start + length
        if nxt is not None and nxt - gap_start < 0.3:
            continue
        gap_end = nxt if nxt is not None else DURATION_S
        filler_end = gap_end if nxt is not None else (DURATION_S - SYLLABLE_S if end == "moving" else gap_start)
        if (nxt is not None and not rest_in_pauses) or (nxt is None and end == "moving"):
            for t in np.arange(gap_start, filler_end - 1e-9, SYLLABLE_S):
                keys.append((t + lag_s, keys[-1][1]))
                keys.append((t + lag_s + 0.6 * SYLLABLE_S, target(k, float(rng.uniform(0.2, 1.0)))))
                k += 1
        elif nxt is not None or end == "rest":
            keys.append((gap_start + lag_s, keys[-1][1]))
            keys.append((gap_start + lag_s + (0.25 if nxt is not None else 0.4), REST.copy()))
    return min_jerk(keys)


def metronome() -> MotionStream:
    """Two poses swung between every 0.6 s from start to end, torso still: the issue's "before"."""
    keys = []
    for k, t in enumerate(np.arange(0.0, DURATION_S + 1e-9, 0.6)):
        pose = REST.copy()
        pose[ARM_COLS] += 0.5 if k % 2 else -0.5
        keys.append((float(t), pose))
    return min_jerk(keys)


@pytest.fixture(scope="module")
def audio() -> np.ndarray:
    return speech_audio()


@pytest.fixture(scope="module")
def good(audio: np.ndarray):
    return evaluate_behaviour(audio, RATE, stroke_motion(), REST_POSE)


# ----- speech and pauses -------------------------------------------------------------------------


def test_speech_span_and_pauses_come_from_the_intensity(audio: np.ndarray) -> None:
    speech = segment_speech(audio, RATE)
    bursts = [(start, start + 0.8 * length) for start, length, _ in syllables()]
    phrase_ends = [max(end for start, end in bursts if start < phrase_end) for _, phrase_end in PHRASES]
    # Hann-shaped bursts: their first and last few ms are below the threshold
    assert speech.start_s == pytest.approx(0.5, abs=0.06)
    assert speech.end_s == pytest.approx(phrase_ends[-1], abs=0.06)
    # the gaps between a phrase's syllables (20 % of each) are not pauses; the phrase breaks are
    assert speech.pauses.shape == (2, 2)
    np.testing.assert_allclose(speech.pauses, [[phrase_ends[0], 5.0], [phrase_ends[1], 9.5]], atol=0.06)


def test_a_recording_without_sound_is_refused() -> None:
    with pytest.raises(ValueError, match="no frame is above the speech threshold"):
        segment_speech(np.zeros(RATE), RATE)


# ----- (a) rest in pauses ------------------------------------------------------------------------


def test_resting_in_pauses_meets_the_ratio(good) -> None:
    assert good.pause.n_pauses == 2
    assert good.pause.pause_s == pytest.approx(float(np.sum(np.diff(good.speech.pauses, axis=1) - 0.3)), abs=0.03)
    # still after the return to rest, which ends 0.2 s (the lag) after the skipped first 0.3 s
    assert good.pause.ratio < 0.15
    assert good.checks()["a_pause_ratio"] is True


def test_moving_through_pauses_misses_the_ratio(audio: np.ndarray) -> None:
    report = evaluate_behaviour(audio, RATE, stroke_motion(rest_in_pauses=False), REST_POSE)
    assert report.pause.ratio > 0.7
    assert report.checks()["a_pause_ratio"] is False


# ----- (b) coupling to the envelope --------------------------------------------------------------


def test_motion_following_the_envelope_by_0_3_s_is_found_at_that_lag(audio: np.ndarray) -> None:
    report = evaluate_behaviour(audio, RATE, stroke_motion(lag_s=0.3), REST_POSE)
    assert report.coupling.best_lag_s == pytest.approx(0.3, abs=0.1)
    assert report.coupling.best_r >= 0.5
    assert report.checks()["b_correlation"] is True


def test_motion_a_second_late_or_metronomic_misses_the_correlation(audio: np.ndarray) -> None:
    late = evaluate_behaviour(audio, RATE, stroke_motion(lag_s=1.0), REST_POSE)
    steady = evaluate_behaviour(audio, RATE, metronome(), REST_POSE)
    for report in (late, steady):
        assert report.coupling.best_r < 0.3
        assert report.checks()["b_correlation"] is False


# ----- (c) return to rest ------------------------------------------------------------------------


def test_returning_to_rest_after_speech_is_timed(good) -> None:
    # back to rest within 0.4 s after the last syllable ends, which is 0.2 s (the lag) late
    assert good.settling.settle_s is not None
    assert 0.3 <= good.settling.settle_s <= 0.8
    assert good.settling.observed_s == pytest.approx(DURATION_S - good.speech.end_s, abs=0.02)
    assert good.checks()["c_settle"] is True


@pytest.mark.parametrize("end", ["moving", "held"])
def test_moving_on_or_holding_a_gesture_never_rests(audio: np.ndarray, end: str) -> None:
    report = evaluate_behaviour(audio, RATE, stroke_motion(end=end), REST_POSE)
    assert report.settling.settle_s is None
    assert report.settling.final_pose_distance > 0.15 or report.settling.final_speed > 0.1
    assert report.checks()["c_settle"] is False


# ----- (d) variety -------------------------------------------------------------------------------


def test_many_poses_are_many_clusters_without_loops(good) -> None:
    variety = good.variety
    # every stroke goes to a new pose: about one minimum and one cluster per syllable
    assert variety.n_minima >= 30
    assert variety.clusters_per_10s >= 20
    assert variety.top_two_share < 0.3
    assert variety.loop_share < 0.05
    checks = good.checks()
    assert checks["d_clusters"] is True and checks["d_top_two"] is True


def test_two_alternating_poses_miss_the_variety_floors_and_loop(audio: np.ndarray) -> None:
    report = evaluate_behaviour(audio, RATE, stroke_motion(target=alternating_targets), REST_POSE)
    # the two poses, and rest in the pauses
    assert report.variety.n_clusters == 3
    assert report.variety.top_two_share > 0.8
    assert report.variety.loop_share > 0.5
    checks = report.checks()
    assert checks["d_clusters"] is False and checks["d_top_two"] is False


# ----- (e) whole body ----------------------------------------------------------------------------


def test_torso_and_head_taking_part_meets_the_share(good) -> None:
    assert AXIAL and all(name.startswith(("abdomen", "neck")) for name in AXIAL)
    assert good.whole_body.axial_share >= 0.1
    assert good.checks()["e_axial_share"] is True


def test_a_still_torso_misses_the_share(audio: np.ndarray) -> None:
    report = evaluate_behaviour(audio, RATE, stroke_motion(target=random_targets(torso=False)), REST_POSE)
    assert report.whole_body.axial_share == pytest.approx(0.0, abs=1e-9)
    assert report.checks()["e_axial_share"] is False


# ----- everything together, and bad input --------------------------------------------------------


def test_the_designed_stream_meets_every_floor_and_the_metronome_none(audio: np.ndarray, good) -> None:
    assert all(good.checks().values())
    before = evaluate_behaviour(audio, RATE, metronome(), REST_POSE).checks()
    assert not any(before.values())


def test_floors_are_the_issue_s() -> None:
    floors = Floors()
    assert (floors.max_pause_ratio, floors.min_correlation, floors.max_settle_s) == (0.5, 0.3, 2.0)
    assert (floors.min_clusters_per_10s, floors.max_top_two_share, floors.min_axial_share) == (3.0, 0.6, 0.1)


def test_motion_on_an_irregular_clock_gives_the_same_figures(audio: np.ndarray, good) -> None:
    regular = stroke_motion()
    # 5 % of the messages lost, stamps jittered by up to 2 ms (the simulator publishes at 100 Hz)
    rng = np.random.default_rng(3)
    keep = np.sort(rng.choice(regular.times_s.size, size=regular.times_s.size * 19 // 20, replace=False))
    stamps = np.sort(regular.times_s[keep] + rng.uniform(-0.002, 0.002, keep.size))
    jittered = MotionStream(stamps, NAMES, regular.positions[keep], regular.velocities[keep])
    report = evaluate_behaviour(audio, RATE, jittered, REST_POSE)
    assert report.pause.ratio == pytest.approx(good.pause.ratio, abs=0.02)
    assert report.coupling.best_lag_s == good.coupling.best_lag_s
    assert report.whole_body.axial_share == pytest.approx(good.whole_body.axial_share, abs=0.02)


def test_bad_motion_input_names_the_problem(audio: np.ndarray) -> None:
    times = np.arange(10) * 0.01
    with pytest.raises(ValueError, match=r"MotionStream.velocities: expected shape \(10, 2\)"):
        MotionStream(times, ("a", "b"), np.zeros((10, 2)), np.zeros((10, 3)))
    with pytest.raises(ValueError, match="not sorted"):
        MotionStream(times[::-1], ("a", "b"), np.zeros((10, 2)), np.zeros((10, 2)))
    arms_only = MotionStream(times, ("left_elbow", "neck_x"), np.zeros((10, 2)), np.zeros((10, 2)))
    with pytest.raises(KeyError, match="rest pose has no angle for arm joints"):
        evaluate_behaviour(audio, RATE, arms_only, {"neck_x": 0.0})
    no_arms = MotionStream(times, ("neck_x",), np.zeros((10, 1)), np.zeros((10, 1)))
    with pytest.raises(ValueError, match="no arm joints"):
        evaluate_behaviour(audio, RATE, no_arms, REST_POSE)


# ----- (f) stroke timing -----------------------------------------------------------------------------

def stress_strokes(lag_s: float) -> MotionStream:
    """A large stroke on each loud syllable (loudness >= 0.8), ``lag_s`` after its intensity peak, else held."""
    keys: list[tuple[float, np.ndarray]] = [(0.0, REST.copy())]
    k = 0
    for start, length, loudness in syllables():
        if loudness < 0.8:
            continue
        peak = start + 0.4 * length  # the burst's (Hanning) middle
        pose = REST.copy()
        pose[ARM_COLS] += 0.7 if k % 2 else -0.7
        keys += [(peak + lag_s - 0.15, keys[-1][1]), (peak + lag_s + 0.15, pose)]  # speed peak at the middle
        k += 1
    return min_jerk(keys)


def stress_of(motion: MotionStream) -> tuple:
    table = syllables()
    peaks = np.array([start + 0.4 * length for start, length, _ in table])
    loud = np.array([loudness for _, _, loudness in table])
    uniform = motion.resampled(STEP_S)
    speed = arm_speed(uniform, ARM)
    stressed = stressed_syllables(peaks, loud, quantile=float(np.mean(loud < 0.8)))
    return (stroke_timing(stressed, uniform.times_s, speed),
            stroke_timing(chance_times(peaks), uniform.times_s, speed))


def test_strokes_on_the_stressed_syllables_are_on_time_and_above_chance() -> None:
    on_stress, chance = stress_of(stress_strokes(0.05))
    assert on_stress.n_stressed >= 5 and on_stress.n_with_stroke == on_stress.n_stressed
    assert on_stress.median_lag_s == pytest.approx(0.05, abs=0.02)
    # (two loud syllables 0.5 s apart: the second's stroke is the faster one in the first's window)
    assert on_stress.on_time_share >= 0.7 and chance.on_time_share < on_stress.on_time_share - 0.4


def test_strokes_half_a_second_late_are_measured_late() -> None:
    late, _ = stress_of(stress_strokes(0.5))
    assert late.median_lag_s == pytest.approx(0.5, abs=0.02)
    assert late.on_time_share == 0.0


def test_a_metronome_is_no_better_than_chance_on_the_stress() -> None:
    on_stress, chance = stress_of(metronome())
    assert abs(on_stress.on_time_share - chance.on_time_share) < 0.2
    with pytest.raises(ValueError, match="shape"):
        stressed_syllables(np.zeros(3), np.zeros(2))


# ----- (f) per stress group --------------------------------------------------------------------------

def beats_at(times_s: list[float], sizes: list[float]) -> MotionStream:
    """One stroke per time (its speed peak there, 0.3 s long), ``sizes`` each arm joint's swing (rad), the
    swings alternately down and up."""
    keys: list[tuple[float, np.ndarray]] = [(0.0, REST.copy())]
    for k, (t, size) in enumerate(zip(times_s, sizes, strict=True)):
        pose = keys[-1][1].copy()
        pose[ARM_COLS] += size if k % 2 else -size
        keys += [(t - 0.15, keys[-1][1]), (t + 0.15, pose)]
    return min_jerk(keys)


def timings(stressed: list[float], motion: MotionStream) -> tuple:
    uniform = motion.resampled(STEP_S)
    speed = arm_speed(uniform, ARM)
    peaks = np.asarray(stressed)
    return (stroke_timing(peaks, uniform.times_s, speed), grouped_stroke_timing(peaks, uniform.times_s, speed),
            shifted_stroke_timing(peaks, uniform.times_s, speed))


def test_stressed_syllables_close_together_form_one_group() -> None:
    groups = stress_groups(np.array([2.0, 1.0, 1.2, 1.45, 3.0]))
    assert [g.tolist() for g in groups] == [[1.0, 1.2, 1.45], [2.0], [3.0]]
    assert stress_groups(np.zeros(0)) == []


def test_a_later_syllables_faster_stroke_is_not_credited_to_the_earlier_one() -> None:
    # stressed syllables 0.5 s apart, each with its own stroke 0.05 s after it, each faster than the last:
    # per syllable, the first of each pair gets the second's (faster) stroke, 0.55 s late
    stressed = [1.0 + 1.6 * k + 0.5 * j for k in range(5) for j in range(2)]
    strokes = [t + 0.05 for t in stressed]
    per_syllable, per_group, shifted = timings(stressed, beats_at(strokes, [0.3, 0.6] * 5))
    assert per_syllable.lags_s[::2].tolist() == pytest.approx([0.55] * 5, abs=0.02)
    assert per_syllable.on_time_share == 0.5
    assert per_group.n_stressed == 10 and per_group.n_with_stroke == 10
    assert per_group.median_lag_s == pytest.approx(0.05, abs=0.02) and per_group.on_time_share == 1.0
    assert shifted.on_time_share < per_group.on_time_share - 0.4


def test_strokes_late_by_half_a_second_are_late_per_group_too() -> None:
    stressed = [1.0 + 1.6 * k for k in range(8)]
    _, per_group, shifted = timings(stressed, beats_at([t + 0.5 for t in stressed], [0.6] * 8))
    assert per_group.median_lag_s == pytest.approx(0.5, abs=0.02) and per_group.on_time_share == 0.0
    assert shifted.n_stressed == 8 * 22


def test_one_stroke_for_a_group_is_on_time_on_any_of_its_syllables() -> None:
    # three stressed syllables 0.2 s apart, the stroke on the second; a faster stroke 0.6 s after the group's
    # last syllable belongs to the group (within the window) and makes it late
    stressed = [1.0, 1.2, 1.4, 4.0, 4.2, 4.4]
    _, on_time, _ = timings(stressed, beats_at([1.25, 4.25], [0.6, 0.6]))
    assert on_time.n_stressed == 2 and on_time.lags_s.tolist() == pytest.approx([0.05, 0.05], abs=0.02)
    _, late, _ = timings(stressed, beats_at([1.25, 2.0, 4.25], [0.3, 0.9, 0.6]))
    assert late.lags_s[0] == pytest.approx(0.6, abs=0.02) and late.on_time_share == 0.5
