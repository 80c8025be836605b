"""The watchdog / e-stop state machine of the planner node, with an injected clock (no ROS, no sleeping)."""

from __future__ import annotations

from pathlib import Path

import pytest

from motion_planner.watchdog import SafetyMode, SafetySupervisor, read_latched_estop, write_latched_estop

TIMEOUT, HOLD = 0.5, 2.0


@pytest.fixture
def supervisor() -> SafetySupervisor:
    return SafetySupervisor(TIMEOUT, HOLD)


def test_idle_motion_before_the_first_horizon_is_not_a_watchdog_trip(supervisor: SafetySupervisor) -> None:
    assert supervisor.update(0.0) is SafetyMode.RUNNING
    assert supervisor.update(100.0) is SafetyMode.RUNNING


def test_horizons_stopping_hold_then_rest_then_resume(supervisor: SafetySupervisor) -> None:
    supervisor.on_horizon(1.0)
    assert supervisor.update(1.0 + TIMEOUT) is SafetyMode.RUNNING
    hold_from = 1.0 + TIMEOUT + 0.01
    assert supervisor.update(hold_from) is SafetyMode.HOLD
    assert supervisor.update(hold_from + HOLD - 0.01) is SafetyMode.HOLD
    assert supervisor.update(hold_from + HOLD) is SafetyMode.REST
    assert supervisor.update(hold_from + 60.0) is SafetyMode.REST  # stays at rest
    supervisor.on_horizon(hold_from + 61.0)
    assert supervisor.mode is SafetyMode.RUNNING
    # the hold timer restarts from the next trip, not the old one
    assert supervisor.update(hold_from + 61.0 + TIMEOUT + 0.01) is SafetyMode.HOLD


def test_horizon_during_hold_resumes_before_rest(supervisor: SafetySupervisor) -> None:
    supervisor.on_horizon(0.0)
    assert supervisor.update(0.6) is SafetyMode.HOLD
    supervisor.on_horizon(1.0)
    assert supervisor.update(1.1) is SafetyMode.RUNNING


def test_estop_wins_and_release_needs_a_fresh_horizon(supervisor: SafetySupervisor) -> None:
    supervisor.on_horizon(0.0)
    supervisor.on_estop(True, 0.1)
    assert supervisor.mode is SafetyMode.ESTOP and supervisor.estop_active
    for t in (0.2, 0.5, 1.0):  # horizons keep arriving: still stopped
        supervisor.on_horizon(t)
        assert supervisor.mode is SafetyMode.ESTOP
    supervisor.on_estop(True, 1.1)  # repeated true: still latched
    assert supervisor.mode is SafetyMode.ESTOP
    supervisor.on_estop(False, 1.2)
    assert supervisor.mode is SafetyMode.RELEASED  # the horizon of t=1.0 is older than the release
    assert supervisor.update(1.3) is SafetyMode.RELEASED
    supervisor.on_horizon(1.4)
    assert supervisor.mode is SafetyMode.RUNNING


def test_release_without_horizons_rests_after_the_hold_time(supervisor: SafetySupervisor) -> None:
    supervisor.on_estop(True, 0.0)
    supervisor.on_estop(False, 1.0)
    assert supervisor.update(1.0 + HOLD - 0.01) is SafetyMode.RELEASED
    assert supervisor.update(1.0 + HOLD) is SafetyMode.REST
    supervisor.on_horizon(5.0)
    assert supervisor.mode is SafetyMode.RUNNING


def test_estop_from_rest_and_false_without_true_changes_nothing(supervisor: SafetySupervisor) -> None:
    supervisor.on_estop(False, 0.0)
    assert supervisor.mode is SafetyMode.RUNNING  # a release that was never pressed
    supervisor.on_horizon(0.0)
    supervisor.update(1.0)
    assert supervisor.update(1.0 + HOLD) is SafetyMode.REST
    supervisor.on_estop(True, 4.0)
    assert supervisor.mode is SafetyMode.ESTOP
    assert not SafetyMode.ESTOP.moving and SafetyMode.RUNNING.moving


@pytest.mark.parametrize("timeout, hold", [(0.0, 1.0), (0.5, -1.0), (float("nan"), 1.0), (0.5, float("inf"))])
def test_bad_timings_are_named(timeout: float, hold: float) -> None:
    with pytest.raises(ValueError, match=r"timeout_s|hold_s"):
        SafetySupervisor(timeout, hold)


def test_a_starting_planner_holds_until_it_hears_the_estop_state() -> None:
    supervisor = SafetySupervisor(0.5, 2.0, start_held_s=1.0)
    assert supervisor.update(0.5) is SafetyMode.STARTING
    supervisor.on_estop(True, 0.6)  # a latched e-stop arrives: it stays stopped, never moving in between
    assert supervisor.update(5.0) is SafetyMode.ESTOP
    quiet = SafetySupervisor(0.5, 2.0, start_held_s=1.0)
    assert quiet.update(0.99) is SafetyMode.STARTING
    assert quiet.update(1.0) is SafetyMode.RUNNING  # nobody publishes an e-stop: idle motion may start
    heard = SafetySupervisor(0.5, 2.0, start_held_s=1.0)
    heard.on_estop(False, 0.2)
    assert heard.update(0.3) is SafetyMode.RUNNING


def test_require_release_holds_until_an_explicit_false() -> None:
    supervisor = SafetySupervisor(0.5, 2.0, start_held_s=1.0, require_release=True)
    assert supervisor.update(100.0) is SafetyMode.STARTING
    supervisor.on_estop(False, 100.0)
    assert supervisor.update(100.1) is SafetyMode.RUNNING


def test_a_remembered_estop_survives_a_restart_until_released(tmp_path: Path) -> None:
    state = tmp_path / "estop.json"
    assert read_latched_estop(state) is False  # no file: nothing latched
    write_latched_estop(state, True)
    supervisor = SafetySupervisor(0.5, 2.0, start_held_s=1.0, estop_latched=read_latched_estop(state))
    assert supervisor.update(50.0) is SafetyMode.ESTOP
    supervisor.on_estop(False, 50.0)
    assert supervisor.update(50.1) is SafetyMode.RELEASED  # and a fresh horizon is still needed
    state.write_text("{\"estop\": \"maybe\"}")
    with pytest.raises(ValueError, match=r"estop\.json"):
        read_latched_estop(state)


def test_deadman_brakes_without_heartbeats_and_resumes_after_heartbeat_and_horizon() -> None:
    supervisor = SafetySupervisor(5.0, 5.0, deadman_timeout_s=0.2)
    assert supervisor.update(0.0) is SafetyMode.DEADMAN  # never pressed
    supervisor.on_heartbeat(True, 0.1)
    supervisor.on_horizon(0.1)
    assert supervisor.update(0.25) is SafetyMode.RUNNING
    assert supervisor.update(0.31) is SafetyMode.DEADMAN  # heartbeats stopped
    supervisor.on_heartbeat(True, 0.4)
    assert supervisor.update(0.4) is SafetyMode.RELEASED  # back, but no fresh horizon yet
    supervisor.on_horizon(0.45)
    assert supervisor.update(0.45) is SafetyMode.RUNNING
    supervisor.on_heartbeat(False, 0.5)  # released on purpose
    assert supervisor.update(0.5) is SafetyMode.DEADMAN
    supervisor.on_estop(True, 0.6)
    assert supervisor.update(0.6) is SafetyMode.ESTOP  # the e-stop wins


def test_a_known_but_silent_estop_publisher_extends_the_start_hold_to_its_maximum() -> None:
    """On a busy machine a latched e-stop state arrives seconds after its publisher is discovered: while a
    publisher is in the graph but has not been heard, the start hold lasts up to start_held_max_s."""
    supervisor = SafetySupervisor(0.5, 2.0, start_held_s=1.0, start_held_max_s=5.0)
    supervisor.on_estop_publisher(True, 0.5)
    assert supervisor.update(3.0) is SafetyMode.STARTING  # past start_held_s, the publisher not heard yet
    supervisor.on_estop(True, 3.5)  # the latched state arrives: stop, never having moved
    assert supervisor.mode is SafetyMode.ESTOP
    silent = SafetySupervisor(0.5, 2.0, start_held_s=1.0, start_held_max_s=5.0)
    silent.on_estop_publisher(True, 0.5)
    assert silent.update(4.9) is SafetyMode.STARTING and silent.update(5.0) is SafetyMode.RUNNING
    nobody = SafetySupervisor(0.5, 2.0, start_held_s=1.0, start_held_max_s=5.0)
    nobody.on_estop_publisher(False, 0.5)
    assert nobody.update(1.0) is SafetyMode.RUNNING  # no publisher: the plain start hold
