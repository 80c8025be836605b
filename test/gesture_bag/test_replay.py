"""The replay schedule (no DDS): due times at rate 1, faster rates, as fast as possible, pause/resume."""

from __future__ import annotations

import math

import pytest

from gesture_bag.replay import ReplaySchedule, parse_remaps, timing_summary

S = 1_000_000_000


def test_rate_one_keeps_recorded_intervals() -> None:
    schedule = ReplaySchedule(bag_start_ns=10 * S, rate=1.0, wall_start_s=100.0)
    assert schedule.due_s(10 * S) == 100.0
    assert schedule.due_s(12 * S + S // 2) == pytest.approx(102.5)
    assert schedule.bag_time_ns(101.25) == 11 * S + S // 4


def test_faster_rate_divides_intervals_and_clock_runs_faster() -> None:
    schedule = ReplaySchedule(bag_start_ns=0, rate=4.0, wall_start_s=0.0)
    assert schedule.due_s(2 * S) == pytest.approx(0.5)
    assert schedule.bag_time_ns(0.5) == 2 * S
    slow = ReplaySchedule(bag_start_ns=0, rate=0.5, wall_start_s=0.0)
    assert slow.due_s(S) == pytest.approx(2.0)


def test_rate_zero_makes_everything_due_now() -> None:
    schedule = ReplaySchedule(bag_start_ns=0, rate=0.0, wall_start_s=5.0)
    assert schedule.as_fast_as_possible
    assert schedule.due_s(10**15) == -math.inf
    with pytest.raises(ValueError, match="as fast as possible"):
        schedule.bag_time_ns(6.0)


def test_pause_freezes_bag_time_and_resume_shifts_the_schedule() -> None:
    schedule = ReplaySchedule(bag_start_ns=0, rate=1.0, wall_start_s=0.0)
    schedule.pause(1.0)
    assert schedule.paused
    assert schedule.bag_time_ns(3.0) == S  # frozen while paused
    schedule.resume(4.0)  # paused for 3 s
    assert schedule.due_s(2 * S) == pytest.approx(5.0)
    assert schedule.bag_time_ns(5.0) == 2 * S


@pytest.mark.parametrize("rate", [-1.0, math.nan, math.inf])
def test_bad_rate_is_rejected(rate: float) -> None:
    with pytest.raises(ValueError, match="replay rate"):
        ReplaySchedule(0, rate, 0.0)


def test_timing_summary_percentiles_in_milliseconds() -> None:
    summary = timing_summary([0.001] * 99 + [0.010])
    assert summary.count == 100
    assert summary.p50_ms == pytest.approx(1.0)
    assert summary.max_ms == pytest.approx(10.0)
    assert 1.0 < summary.p99_ms <= 10.0
    assert "p99" in str(summary)
    assert timing_summary([]).count == 0


def test_remaps_parse_and_bad_entries_are_named() -> None:
    assert parse_remaps(["/a:=/b", " /c := /d "]) == {"/a": "/b", "/c": "/d"}
    with pytest.raises(ValueError, match="'/a=/b'"):
        parse_remaps(["/a=/b"])
    with pytest.raises(ValueError, match="from:=to"):
        parse_remaps([":=/b"])
