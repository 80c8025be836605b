"""OnlineGrid: syllables fed one by one give the x_t of time_grid offline; bad syllables are dropped with a reason."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gesture_model.online_grid import (
    SPEAKER_NORMALIZED_RANGES,
    OnlineGrid,
    Syllable,
    check_syllable,
    stream_syllables,
)
from gesture_model.time_grid import ProsodyGrid, SyllableTable, common_grid, prosody_on_grid

FLOOR_DB = 42.0


def random_syllables(rng: np.random.Generator, duration_s: float, first_voiced: bool = True) -> list[Syllable]:
    """Syllables of 0.08-0.4 s in runs separated by pauses; some unvoiced, some without a slope."""
    syllables = []
    t = float(rng.uniform(0.0, 0.6))
    while True:
        length = float(rng.uniform(0.08, 0.4))
        if t + length > duration_s:
            break
        voiced = (first_voiced and not syllables) or rng.random() > 0.25
        f0 = float(rng.uniform(90, 300)) if voiced else math.nan
        slope = float(rng.normal(0, 200)) if voiced and rng.random() > 0.2 else math.nan
        syllables.append(Syllable(t, t + length, f0, slope, float(rng.uniform(55, 80)),
                                  float(rng.uniform(0.3, 1.0)) if voiced else 0.0, seq=len(syllables)))
        t += length + (float(rng.uniform(0.3, 2.0)) if rng.random() < 0.2 else 0.0)
    return syllables


def offline_grid(syllables: list[Syllable], duration_s: float) -> ProsodyGrid:
    table = SyllableTable(*(np.array([getattr(s, name) for s in syllables]) for name in (
        "start_s", "end_s", "mean_f0_hz", "mean_df0_dt_hz_per_s", "mean_intensity_db", "voiced_fraction")))
    return prosody_on_grid(table, common_grid(duration_s, duration_s), FLOOR_DB)


def offline_x(syllables: list[Syllable], duration_s: float) -> np.ndarray:
    return offline_grid(syllables, duration_s).x


def first_voiced_f0(syllables: list[Syllable], duration_s: float) -> float:
    """Offline, steps before the first voiced step carry that step's F0 (a look-ahead the stream cannot do)."""
    prosody = offline_grid(syllables, duration_s)
    return float(prosody.x[np.flatnonzero(prosody.voiced_fraction > 0)[0], 0])


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), lateness=st.floats(0.4, 1.0), first_voiced=st.booleans())
def test_streamed_syllables_give_the_offline_x(seed: int, lateness: float, first_voiced: bool) -> None:
    rng = np.random.default_rng(seed)
    duration = 20.0
    syllables = random_syllables(rng, duration, first_voiced)
    expected = offline_x(syllables, duration)
    assert expected.shape == (60, 3)
    grid = OnlineGrid(FLOOR_DB, first_voiced_f0(syllables, duration), lateness_s=lateness)
    steps, verdicts = stream_syllables(grid, syllables, end_s=duration + lateness)
    assert all(v.status == "accepted" for v in verdicts)
    assert [s.index for s in steps] == list(range(len(steps)))
    online = np.array([s.x for s in steps])[: expected.shape[0]]
    np.testing.assert_allclose(online, expected, rtol=0, atol=1e-9)


def test_syllables_published_after_a_delay_within_the_allowance_change_nothing() -> None:
    rng = np.random.default_rng(3)
    syllables = random_syllables(rng, 30.0)
    grid = OnlineGrid(FLOOR_DB, first_voiced_f0(syllables, 30.0), lateness_s=0.8)
    steps = []
    for syllable in syllables:
        # arrival within the allowance after the syllable's start (syllables last <= 0.4 s)
        now = syllable.end_s + float(rng.uniform(0.0, 0.4))
        steps += grid.advance(now)
        assert grid.add(syllable, now).status == "accepted"
    steps += grid.advance(31.0)
    expected = offline_x(syllables, 30.0)
    np.testing.assert_allclose(np.array([s.x for s in steps])[: len(expected)], expected, atol=1e-9)


def test_steps_wait_for_the_allowance_in_silence_and_for_speech_that_passes_them() -> None:
    grid = OnlineGrid(FLOOR_DB, 120.0, lateness_s=0.5)
    assert grid.advance(0.8) == []  # step 0 ends at 1/3 s: complete at 0.833 s
    assert [s.index for s in grid.advance(0.84)] == [0]
    grid.add(Syllable(0.4, 1.05, 150.0, 10.0, 70.0, 1.0), now_s=1.05)
    # the syllable reaches past steps 1 and 2: nothing can add to them any more
    assert [s.index for s in grid.advance(1.05)] == [1, 2]


def test_silent_step_is_the_floor_with_the_carried_f0() -> None:
    grid = OnlineGrid(FLOOR_DB, 120.0, lateness_s=0.0)
    grid.add(Syllable(0.0, 1 / 3, 180.0, 50.0, 70.0, 1.0), now_s=0.34)
    first, second = grid.advance(2 / 3 + 1e-3)
    np.testing.assert_allclose(first.x, [180.0, 50.0, 70.0])
    np.testing.assert_allclose(second.x, [180.0, 0.0, FLOOR_DB])
    assert (second.speech_fraction, second.voiced_fraction) == (0.0, 0.0)


def test_partial_step_uses_only_the_part_heard_so_far() -> None:
    grid = OnlineGrid(FLOOR_DB, 120.0, lateness_s=0.5)
    grid.add(Syllable(0.0, 0.1, 200.0, 5.0, 70.0, 1.0), now_s=0.1)
    grid.add(Syllable(0.15, 0.2, math.nan, math.nan, 60.0, 0.0), now_s=0.2)
    (partial,) = grid.partial_steps()
    assert partial.index == 0 and partial.observed_s == pytest.approx(0.2)
    # 0.1 s at 70 dB, 0.05 s of gap at the floor, 0.05 s at 60 dB, over the 0.2 s heard
    np.testing.assert_allclose(partial.x, [200.0, 5.0, (0.1 * 70 + 0.05 * FLOOR_DB + 0.05 * 60) / 0.2])
    assert grid.advance(0.2) == []  # the partial step is not emitted


@pytest.mark.parametrize(
    ("change", "field"),
    [
        ({"mean_intensity_db": math.nan}, "mean_intensity_db"),
        ({"mean_intensity_db": 140.0}, "mean_intensity_db"),
        ({"mean_intensity_db": -3.0}, "mean_intensity_db"),
        ({"mean_f0_hz": math.inf}, "mean_f0_hz"),
        ({"mean_f0_hz": 20.0}, "mean_f0_hz"),
        ({"mean_f0_hz": 1500.0}, "mean_f0_hz"),
        ({"mean_df0_dt_hz_per_s": -math.inf}, "mean_df0_dt_hz_per_s"),
        ({"mean_df0_dt_hz_per_s": 5e4}, "mean_df0_dt_hz_per_s"),
        ({"voiced_fraction": 1.5}, "voiced_fraction"),
        ({"voiced_fraction": math.nan}, "voiced_fraction"),
        ({"start_s": math.nan}, "start_s"),
        ({"end_s": 0.9}, "end_s"),  # ends before it starts
        ({"end_s": 7.0}, "end_s"),  # 6 s long
    ],
)
def test_invalid_syllables_are_rejected_naming_the_field(change: dict[str, float], field: str) -> None:
    values = {"start_s": 1.0, "end_s": 1.2, "mean_f0_hz": 150.0, "mean_df0_dt_hz_per_s": 0.0,
              "mean_intensity_db": 70.0, "voiced_fraction": 1.0} | change
    syllable = Syllable(**values)
    grid = OnlineGrid(FLOOR_DB, 120.0)
    verdict = grid.add(syllable, now_s=1.3)
    assert verdict.status == "invalid" and verdict.field == field and field in verdict.message
    assert check_syllable(syllable) == verdict
    # a rejected syllable leaves no trace: the next valid one is accepted
    assert grid.add(Syllable(1.0, 1.2, 150.0, 0.0, 70.0, 1.0), now_s=1.3).accepted


def test_unvoiced_syllable_with_nan_pitch_is_valid() -> None:
    assert check_syllable(Syllable(0.0, 0.2, math.nan, math.nan, 65.0, 0.0)) is None


def test_out_of_order_and_duplicate_syllables_are_dropped() -> None:
    grid = OnlineGrid(FLOOR_DB, 120.0, lateness_s=0.5)
    assert grid.add(Syllable(1.0, 1.2, 150.0, 0.0, 70.0, 1.0, seq=4), now_s=1.2).accepted
    duplicate = grid.add(Syllable(1.0, 1.2, 150.0, 0.0, 70.0, 1.0, seq=4), now_s=1.2)
    older = grid.add(Syllable(0.9, 1.0, 150.0, 0.0, 70.0, 1.0, seq=3), now_s=1.2)
    assert duplicate.status == older.status == "out_of_order"
    assert grid.last_seq == 4


def test_late_syllable_is_dropped_and_a_straddling_one_clipped() -> None:
    grid = OnlineGrid(FLOOR_DB, 120.0, lateness_s=0.2)
    emitted = grid.advance(2.0)  # steps 0..4 ([0, 5/3)) complete by the clock
    assert len(emitted) == 5 and grid.open_from_s == pytest.approx(5 / 3)
    late = grid.add(Syllable(1.0, 1.5, 150.0, 0.0, 70.0, 1.0), now_s=2.0)
    assert late.status == "late" and late.field == "end_s"
    clipped = grid.add(Syllable(1.5, 1.8, 150.0, 0.0, 70.0, 1.0), now_s=2.0)
    assert clipped.status == "clipped" and clipped.clipped_s == pytest.approx(5 / 3 - 1.5)
    (step,) = grid.advance(2.0 + 0.2)
    assert step.index == 5
    # the kept part covers [5/3, 1.8) of step 5 = [5/3, 2)
    assert step.speech_fraction == pytest.approx((1.8 - 5 / 3) * 3)


def test_syllable_far_ahead_of_the_clock_is_rejected_and_does_not_block_later_ones() -> None:
    grid = OnlineGrid(FLOOR_DB, 120.0)
    ahead = grid.add(Syllable(1000.0, 1000.2, 150.0, 0.0, 70.0, 1.0), now_s=1.0)
    assert ahead.status == "invalid" and "clocks" in ahead.message
    assert grid.add(Syllable(0.8, 1.0, 150.0, 0.0, 70.0, 1.0), now_s=1.0).accepted


@pytest.mark.parametrize(
    "kwargs",
    [{"silence_floor": math.nan}, {"steps_per_second": 0.0}, {"lateness_s": -1.0}, {"initial_f0_hz": math.inf}],
)
def test_bad_grid_settings_raise(kwargs: dict[str, float]) -> None:
    settings_ = {"silence_floor": FLOOR_DB, "initial_f0_hz": 120.0} | kwargs
    with pytest.raises(ValueError, match=next(iter(kwargs))):
        OnlineGrid(**settings_)


def test_speaker_normalized_syllables_are_checked_as_z_scores() -> None:
    z = Syllable(1.0, 1.2, -2.5, 0.4, -1.0, 1.0)  # every raw range would reject these values
    assert check_syllable(z, SPEAKER_NORMALIZED_RANGES) is None
    assert check_syllable(z).field == "mean_intensity_db"  # type: ignore[union-attr]
    absurd = check_syllable(Syllable(1.0, 1.2, 40.0, 0.4, -1.0, 1.0), SPEAKER_NORMALIZED_RANGES)
    assert absurd is not None and absurd.field == "mean_f0_hz" and "z" in absurd.message
    grid = OnlineGrid(-3.0, 0.0, lateness_s=0.5, first_step=3, ranges=SPEAKER_NORMALIZED_RANGES)
    assert grid.add(z, now_s=1.2).accepted
    (step,) = grid.advance(1.9)
    # step 3 = [1, 4/3): 0.2 s of the syllable, the rest at the z-score silence floor
    np.testing.assert_allclose(step.x, [-2.5, 0.4, (0.2 * -1.0 + (1 / 3 - 0.2) * -3.0) * 3])
