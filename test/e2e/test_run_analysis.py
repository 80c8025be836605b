"""The run analysis behind the demo's outputs and the latency benchmarks, on hand-made runs (milliseconds).

What the numbers mean depends on these functions: which horizon "includes" a syllable, where the audio
starts on the ROS clock (the video's sync), which prediction the plot shows for a step, the servo lag.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from gesture_bringup import run_analysis as ra

S = ra.NS_PER_S


def _syllables(seq: list[int], end_s: list[float]) -> ra.Syllables:
    end = np.array([round(e * S) for e in end_s], dtype=np.int64)
    n = len(seq)
    return ra.Syllables(seq=np.array(seq), start_ns=end - S // 10, end_ns=end, peak_ns=end - S // 20,
                        receive_ns=end + S // 20, mean_f0_hz=np.full(n, 120.0), mean_intensity_db=np.full(n, 60.0),
                        normalized_intensity=np.zeros(n))


def _horizons(stamp_s: list[float], last_seq: list[int], first_step_s: list[float] | None = None,
              step0: list[float] | None = None) -> ra.Horizons:
    n = len(stamp_s)
    stamps = np.array([round(t * S) for t in stamp_s], dtype=np.int64)
    means = np.zeros((n, 3, 5))
    if step0 is not None:
        means[:, 0, 2] = step0
    first = np.array([round(t * S) for t in (first_step_s or stamp_s)], dtype=np.int64)
    return ra.Horizons(stamp_ns=stamps, receive_ns=stamps + S // 1000, first_step_ns=first,
                       step_period_s=np.full(n, 1 / 3), means=means, last_syllable_seq=np.array(last_seq),
                       in_silence=np.zeros(n, dtype=bool))


def _run(syllables: ra.Syllables, horizons: ra.Horizons) -> ra.RunData:
    empty = np.zeros(0, dtype=np.int64)
    states = ra.JointStates((), empty, empty, np.zeros((0, 0)), np.zeros((0, 0)))
    trajectories = ra.Trajectories((), empty, empty, empty, np.zeros((0, 0)), empty)
    return ra.RunData(Path("bag"), {}, syllables, horizons, states, trajectories)


def test_a_syllable_counts_from_the_first_horizon_that_has_seen_it() -> None:
    # the horizon at 1.06 s has seen seq 0 only; seq 1 first appears at 1.30 s; seq 2 is covered by the
    # 1.50 s horizon that already saw seq 3 (a horizon includes every syllable up to its newest)
    syllables = _syllables([0, 1, 2, 3], [1.00, 1.20, 1.35, 1.40])
    horizons = _horizons([1.06, 1.30, 1.33, 1.50], [0, 1, 1, 3])
    run = _run(syllables, horizons)
    assert ra.first_horizon_with(syllables, horizons).tolist() == [0, 1, 3, 3]
    assert ra.syllable_to_horizon_latency_s(run) == pytest.approx([0.06, 0.10, 0.15, 0.10])


def test_horizon_order_is_by_stamp_not_by_arrival_in_the_bag() -> None:
    syllables = _syllables([0], [1.0])
    horizons = _horizons([1.40, 1.05], [0, 0])  # recorded out of order
    assert ra.syllable_to_horizon_latency_s(_run(syllables, horizons)) == pytest.approx([0.05])


def test_a_syllable_no_horizon_includes_is_left_out_not_counted_as_zero() -> None:
    run = _run(_syllables([0, 1], [1.0, 2.0]), _horizons([1.1], [0]))
    assert ra.syllable_to_horizon_latency_s(run) == pytest.approx([0.1])


def test_audio_origin_is_recovered_exactly_and_deviation_reports_a_mismatch() -> None:
    origin = 1_797_000_000_123_456_789
    offline_seq = np.array([0, 1, 2])
    offline_start = np.array([0.41, 0.9, 1.37])
    online = origin + np.round(offline_start * S).astype(np.int64)
    assert ra.audio_origin_ns(offline_seq, online, offline_seq, offline_start) == (origin, 0.0)
    moved = online.copy()
    moved[2] += S // 100  # one syllable 10 ms off: reported, median unaffected
    found, deviation = ra.audio_origin_ns(offline_seq, moved, offline_seq, offline_start)
    assert found == origin and deviation == pytest.approx(0.01)
    with pytest.raises(ValueError, match="no syllable seq"):
        ra.audio_origin_ns(np.array([7]), online[:1], offline_seq, offline_start)


def test_plot_shows_the_last_prediction_made_for_each_step() -> None:
    horizons = _horizons([0.0, 0.1, 0.4], [0, 0, 0], first_step_s=[0.0, 0.0, 1 / 3], step0=[-1.0, -2.0, -3.0])
    steps, prediction = ra.current_step_prediction(horizons)
    assert steps.tolist() == [0, round(S / 3)]
    assert prediction[:, 2].tolist() == [-2.0, -3.0]


def test_joint_speed_is_the_norm_over_the_chosen_joints() -> None:
    empty = np.zeros(2, dtype=np.int64)
    states = ra.JointStates(("a", "b", "c"), empty, empty, np.zeros((2, 3)), np.array([[3.0, 4.0, 100.0],
                                                                                       [0.0, 1.0, 0.0]]))
    assert ra.joint_speed(states, ["a", "b"]).tolist() == [5.0, 1.0]
    assert ra.joint_speed(states, ["missing"]).tolist() == [0.0, 0.0]


def test_servo_lag_finds_the_delay_of_executed_behind_commanded_velocity() -> None:
    t = np.arange(0, 4.0, 0.01)
    rng = np.random.default_rng(0)
    commanded = np.convolve(rng.normal(size=t.size), np.ones(15) / 15, mode="same")
    delay = 0.04
    executed = np.interp(t - delay, t, commanded)
    stamps = np.round(t * S).astype(np.int64)
    states = ra.JointStates(("j",), stamps, stamps, np.zeros((t.size, 1)), executed[:, None])
    trajectories = ra.Trajectories(("j",), stamps, stamps, stamps, commanded[:, None], np.arange(t.size))
    run = ra.RunData(Path("bag"), {}, _syllables([], []), _horizons([], []), states, trajectories)
    assert ra.servo_lag_s(run) == pytest.approx(delay, abs=0.006)


def test_percentiles_text_names_count_p50_p99() -> None:
    text = ra.percentiles_ms(np.array([0.01, 0.02, 0.03]))
    assert "n=   3" in text and "p50=   20.0 ms" in text
    assert ra.percentiles_ms(np.zeros(0)) == "n=0"
