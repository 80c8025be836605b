"""SimClock: sim time <-> node-clock stamps, in real time, at a real-time factor, and headless."""

import pytest

from gesture_sim.sim_clock import SimClock


def test_real_time_stamps_start_at_the_first_non_zero_reading_and_invert() -> None:
    clock = SimClock(realtime_factor=2.0, headless=False)
    assert not clock.start(0.0) and clock.origin_s is None  # use_sim_time before the first /clock
    assert clock.sim_time_of(123.0) == 0.0  # stamped before the start: starts with the simulation
    assert clock.start(100.0) and not clock.start(105.0)  # fixed once
    assert clock.target(101.0) == pytest.approx(2.0)
    assert clock.stamp_s(3.0) == pytest.approx(101.5)
    assert clock.sim_time_of(clock.stamp_s(3.0)) == pytest.approx(3.0)


def test_headless_stamps_are_sim_time() -> None:
    clock = SimClock(realtime_factor=1.0, headless=True)
    assert not clock.start(50.0) and clock.origin_s is None
    assert clock.stamp_s(4.25) == 4.25 and clock.sim_time_of(4.25) == 4.25
