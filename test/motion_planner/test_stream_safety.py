"""The node's stream function (SafeStream + SafetySupervisor), ROS-free: every point it produces respects
the limits, whatever the horizons, libraries, e-stops, watchdog trips and stalls; bad horizons are named."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pytest
from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import strategies as st

from gesture_motion.limits import JointLimitArrays, check_trajectory
from motion_planner.closed_loop import ClosedLoop
from motion_planner.joint_map import load_joint_map
from motion_planner.planner import AnimationStream, PlannerConfig
from motion_planner.segment_library import SegmentLibrary
from motion_planner.stream_clock import StreamClock
from motion_planner.trajectory_stream import (
    ClockRate,
    ExecutedTrajectory,
    HorizonLimits,
    HorizonRejected,
    SafeStream,
    ThrottledWarnings,
    validate_horizon,
)
from motion_planner.watchdog import SafetyMode, SafetySupervisor

DT = 0.01
CHARACTER = load_joint_map("character")
LIBRARIES: dict[int, SegmentLibrary] = {}


@pytest.fixture(autouse=True)
def _libraries(make_library: Callable[..., SegmentLibrary]) -> None:
    """Three small synthetic libraries (conftest's generator), built once for the module."""
    for seed in range(3):
        if seed not in LIBRARIES:
            LIBRARIES[seed] = make_library(seed, n_takes=2, frames_per_take=240, amplitude=0.9)


def make_safe_stream(library: SegmentLibrary, start: float = 0.0, points: int = 11,
                     initial: np.ndarray | None = None) -> SafeStream:
    config = PlannerConfig(point_period=DT, idle_speed_rad_s=0.5)

    def make(start_time: float, positions: np.ndarray) -> AnimationStream:
        return AnimationStream(library, CHARACTER, None, config, start_time, positions)

    q0 = CHARACTER.rest_pose if initial is None else initial
    return SafeStream(make, CHARACTER.limits, DT, points, start, q0)


class Run:
    """Drives a SafeStream like the node's timer does, recording what a receiver would execute."""

    def __init__(self, safe: SafeStream, supervisor: SafetySupervisor, sim_lookahead_s: float | None = None) -> None:
        self.safe = safe
        self.supervisor = supervisor
        # set: the node under use_sim_time (catch_up_chunk with this sim-time look-ahead, no prepare)
        self.sim_lookahead_s = sim_lookahead_s
        self.executed = ExecutedTrajectory()
        self.modes: list[SafetyMode] = []
        self.planned_until = -math.inf  # the last chunk's last planned point (its braking tail follows)

    def tick(self, now: float) -> None:
        self.safe.set_mode(self.supervisor.update(now), now)
        self.safe.recover_if_stalled(now)
        if self.sim_lookahead_s is None:
            chunk = self.safe.next_chunk(now)
        else:
            chunk = self.safe.catch_up_chunk(now, self.sim_lookahead_s)
        if chunk is not None:
            self.executed.merge(chunk.times, chunk.positions)
            self.planned_until = chunk.planned_until
        if self.sim_lookahead_s is None:
            self.safe.prepare(now)
        self.modes.append(self.supervisor.mode)

    def onset(self, at: float) -> None:
        """An emphasis onset between two ticks: the node re-plans and streams at once."""
        if self.safe.emphasis_onset(at):
            chunk = (self.safe.next_chunk(at) if self.sim_lookahead_s is None
                     else self.safe.catch_up_chunk(at, self.sim_lookahead_s))
            if chunk is not None:
                self.executed.merge(chunk.times, chunk.positions)
                self.planned_until = chunk.planned_until

    def check(self, limits: JointLimitArrays, initial: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        times, positions = self.executed.arrays()
        assert np.all(np.diff(times) > 0)
        # a receiver interpolates across a gap (after a stall); the points on each side are dt apart
        pieces = np.split(np.arange(len(times)), np.flatnonzero(np.diff(times) > DT * 1.5) + 1)
        previous, velocity = initial, np.zeros_like(initial)
        for piece in pieces:
            rows = np.vstack([previous, positions[piece]])
            problems = check_trajectory(limits, rows, DT, velocity)
            assert not problems, problems[:3]
            previous, velocity = positions[piece[-1]], np.zeros_like(initial)  # held after a stall
        return times, positions


horizon_rows = st.lists(
    st.tuples(st.floats(0.05, 3.0), *[st.floats(-6.0, 4.0)] * 4), min_size=1, max_size=12)
events = st.lists(st.tuples(st.sampled_from(["horizon", "estop", "release", "gap", "stall", "onset"]),
                            st.integers(1, 120)), min_size=3, max_size=10)


@pytest.mark.slow
@settings(max_examples=12, deadline=None, phases=[Phase.explicit, Phase.reuse, Phase.generate],
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(seed=st.integers(0, 2), rows=horizon_rows, period=st.floats(0.1, 1.0), plan=events,
       spread=st.floats(0.0, 2.0), sim_lookahead=st.sampled_from([None, 0.1, 0.5]))
def test_every_point_respects_the_limits(seed: int, rows: list[tuple[float, ...]], period: float,
                                         plan: list[tuple[str, int]], spread: float,
                                         sim_lookahead: float | None) -> None:
    """Random horizons (in and far outside the library's range), e-stops, releases, horizon gaps (the
    watchdog trips: hold, rest), stalls longer than the look-ahead and emphasis onsets (each re-plans what was
    already sent): the executed stream never exceeds a position, velocity or acceleration limit (finite
    differences across chunks), streamed per period as on the ROS clock or in sim-time catch-up chunks."""
    library = LIBRARIES[seed]
    safe = make_safe_stream(library)
    run = Run(safe, SafetySupervisor(0.3, 0.4), sim_lookahead)
    means = np.array(rows, dtype=float)
    stddevs = np.full_like(means, spread)
    now = 0.0
    for kind, ticks in plan:
        if kind == "estop":
            run.supervisor.on_estop(True, now)
        elif kind == "release":
            run.supervisor.on_estop(False, now)
        elif kind == "stall":
            now += 0.05 + ticks * DT  # the node's process did not run
        for k in range(ticks):
            now += DT
            if kind == "onset" and k % 40 == 0:
                run.onset(now + DT * 0.4)
            if kind == "horizon" and k % 33 == 0:
                safe.update_horizon(means, stddevs, now, period)
                run.supervisor.on_horizon(now)
            run.tick(now)
    assert safe.rejected_points == 0, safe.last_problems
    run.check(CHARACTER.limits, CHARACTER.rest_pose)


def test_estop_decelerates_at_the_acceleration_limit_and_holds() -> None:
    library = LIBRARIES[0]
    safe = make_safe_stream(library)
    supervisor = SafetySupervisor(5.0, 5.0)
    run = Run(safe, supervisor)
    means = np.tile(np.quantile(library.parameters, 0.9, axis=0), (9, 1))
    now = 0.0
    for k in range(150):
        now = (k + 1) * DT
        if k % 33 == 0:
            safe.update_horizon(means, np.full_like(means, 0.1), now, 1 / 3)
            supervisor.on_horizon(now)
        run.tick(now)
    pressed = now
    supervisor.on_estop(True, pressed)
    run.tick(pressed)  # the node streams at once on an e-stop message, not at the next period
    for k in range(100):
        now = pressed + (k + 1) * DT
        supervisor.on_horizon(now)  # horizons keep coming: no effect while pressed
        run.tick(now)
    times, positions = run.check(CHARACTER.limits, CHARACTER.rest_pose)
    velocity = np.diff(positions, axis=0) / DT
    t = times[1:]
    before = np.abs(velocity[np.searchsorted(t, pressed) - 1])
    assert before.max() > 0.3, "the test needs motion to stop"
    braking = float(np.max(before / CHARACTER.limits.acceleration))
    # from the press on, every joint's speed falls by a_max * dt per step (not slower) until zero
    after = t >= pressed - 1e-9  # the point due at the press is already a braking one
    speeds = np.abs(velocity[after])
    expected = np.maximum(before - CHARACTER.limits.acceleration * DT * np.arange(1, speeds.shape[0] + 1)[:, None],
                          0.0)
    assert np.all(speeds <= expected + 1e-6), "slower deceleration than the acceleration limit allows"
    stopped = t > pressed + braking + 2 * DT
    assert stopped.sum() > 50 and np.abs(velocity[stopped]).max() == 0.0


def test_watchdog_rest_reaches_the_rest_pose_and_resumes_smoothly() -> None:
    library = LIBRARIES[1]
    initial = np.clip(CHARACTER.rest_pose + 0.3, CHARACTER.limits.lower, CHARACTER.limits.upper)
    safe = make_safe_stream(library, initial=initial)
    supervisor = SafetySupervisor(0.3, 0.5)
    run = Run(safe, supervisor)
    means = np.tile(np.median(library.parameters, axis=0), (9, 1))
    safe.update_horizon(means, np.zeros_like(means), 0.0, 1 / 3)
    supervisor.on_horizon(0.0)
    now = 0.0
    for k in range(800):
        now = (k + 1) * DT
        run.tick(now)
    assert run.modes[-1] is SafetyMode.REST
    _, positions = run.executed.arrays()
    assert np.abs(positions[-1] - CHARACTER.rest_pose).max() < 1e-3
    for k in range(200):
        now += DT
        if k % 20 == 0:
            safe.update_horizon(means, np.zeros_like(means), now, 1 / 3)
            supervisor.on_horizon(now)
        run.tick(now)
    _, positions = run.check(CHARACTER.limits, initial)
    assert run.modes[-1] is SafetyMode.RUNNING
    assert np.abs(np.diff(positions[-100:], axis=0)).max() / DT > 0.05, "no motion after the resume"


def test_stall_restarts_from_where_the_braking_tail_brought_the_receiver() -> None:
    safe = make_safe_stream(LIBRARIES[2])
    supervisor = SafetySupervisor(5.0, 5.0)
    run = Run(safe, supervisor)
    for k in range(100):
        run.tick((k + 1) * DT)
    _, before = run.executed.arrays()
    last = before[-1].copy()  # the end of the last chunk's braking tail, at rest
    run.tick(1.0 + 0.5)  # 0.5 s without a tick: everything sent lies in the past
    assert safe.stalls == 1
    times, positions = run.executed.arrays()
    first_new = positions[np.searchsorted(times, 1.5 - 1e-9)]
    # one step from rest: within a_max dt^2 of where the receiver stopped
    assert np.all(np.abs(first_new - last) <= CHARACTER.limits.acceleration * DT**2 + 1e-12)


def test_a_late_first_tick_starts_from_the_initial_pose_instead_of_rejecting_everything() -> None:
    """A node whose first timer tick comes long after the stream was built (a slow start-up): nothing was
    sent, the receiver is at the initial pose, so the first chunk starts there and moves within the limits
    (before the fix every chunk was rejected, the animation having moved on from the initial pose)."""
    safe = make_safe_stream(LIBRARIES[2])
    run = Run(safe, SafetySupervisor(5.0, 5.0))
    means = np.tile(np.quantile(LIBRARIES[2].parameters, 0.9, axis=0), (9, 1))
    safe.update_horizon(means, np.full_like(means, 0.1), 0.0, 1 / 3)
    for k in range(200):
        run.supervisor.on_horizon(0.5 + k * DT)
        run.tick(0.5 + k * DT)  # first tick 0.5 s after the start
    assert safe.rejected_points == 0, safe.last_problems
    times, positions = run.check(CHARACTER.limits, CHARACTER.rest_pose)
    assert times[0] == pytest.approx(0.5) and len(times) >= 199
    assert np.ptp(positions, axis=0).max() > 0.05, "the character does not move"


# ---- sim time (use_sim_time under a fast /clock) ----------------------------------------------------
def _drive(run: Run, ticks: list[float], means: np.ndarray, press: float | None = None) -> None:
    run.safe.update_horizon(means, np.full_like(means, 0.1), 0.0, 1 / 3)
    run.supervisor.on_horizon(0.0)
    for now in ticks:
        if press is not None and now >= press and not run.supervisor.estop_active:
            run.supervisor.on_estop(True, now)
        run.supervisor.on_horizon(now)
        run.tick(now)


def test_sim_time_chunks_keep_one_point_per_period_and_the_real_time_plan() -> None:
    """20x /clock: a tick every 0.2 s of sim time sends every point not sent yet (those the clock has passed
    too) up to the sim-time look-ahead: one point per 10 ms, the same points as streaming at 1x."""
    library = LIBRARIES[0]
    means = np.tile(np.quantile(library.parameters, 0.8, axis=0), (60, 1))
    real = Run(make_safe_stream(library), SafetySupervisor(5.0, 5.0))
    _drive(real, [(k + 1) * DT for k in range(400)], means)
    fast = Run(make_safe_stream(library), SafetySupervisor(5.0, 5.0), sim_lookahead_s=2.0)
    _drive(fast, [0.2 * k for k in range(20)], means)
    times, positions = fast.check(CHARACTER.limits, CHARACTER.rest_pose)
    assert np.allclose(np.diff(times), DT) and times[0] == pytest.approx(DT) and times[-1] >= 3.8 + 2.0 - 1e-9
    assert fast.safe.stalls == 0 and fast.safe.chunks_sent == 20
    real_times, real_positions = real.executed.arrays()
    common = int(np.searchsorted(real_times, real.planned_until + 1e-9))  # the 1x run's tail is not its plan
    assert np.allclose(real_times[:common], times[:common])
    assert np.abs(real_positions[:common] - positions[:common]).max() < 1e-12
    assert np.abs(np.diff(positions, axis=0)).max() / DT > 0.1, "the test needs motion"


def test_sim_time_estop_replaces_the_future_already_sent() -> None:
    """Points sent up to 2 s of sim time ahead still give way to the stop ramp from the press on."""
    library = LIBRARIES[0]
    means = np.tile(np.quantile(library.parameters, 0.9, axis=0), (60, 1))
    run = Run(make_safe_stream(library), SafetySupervisor(5.0, 5.0), sim_lookahead_s=2.0)
    press = 1.5
    _drive(run, [0.25 * k for k in range(16)], means, press=press)
    times, positions = run.check(CHARACTER.limits, CHARACTER.rest_pose)
    velocity = np.diff(positions, axis=0) / DT
    t = times[1:]
    before = np.abs(velocity[np.searchsorted(t, press) - 1])
    assert before.max() > 0.3, "the test needs motion to stop"
    after = t >= press - 1e-9
    speeds = np.abs(velocity[after])
    expected = np.maximum(before - CHARACTER.limits.acceleration * DT * np.arange(1, speeds.shape[0] + 1)[:, None],
                          0.0)
    assert np.all(speeds <= expected + 1e-6)
    assert np.abs(velocity[t > press + 1.0]).max() == 0.0 and times[-1] > press + 2.0


def test_sim_time_stall_is_a_gap_longer_than_the_sim_lookahead() -> None:
    run = Run(make_safe_stream(LIBRARIES[2]), SafetySupervisor(5.0, 5.0), sim_lookahead_s=2.0)
    for now in (0.0, 0.2, 1.9, 3.9):  # 1.7 and 2.0 s apart: within the 2 s look-ahead
        run.tick(now)
    assert run.safe.stalls == 0
    run.tick(9.0)  # 5.1 s: everything sent lies in the past
    assert run.safe.stalls == 1
    run.check(CHARACTER.limits, CHARACTER.rest_pose)


def test_clock_rate_rises_at_once_decays_slowly_and_never_drops_below_one() -> None:
    rate = ClockRate(decay=0.9, window_s=0.05)
    assert rate.update(0.0, 0.0) == 1.0
    assert rate.update(0.01, 100.0) == 1.0  # a jump of the clock (10 000x), not its rate
    rate.update(0.05, 200.0)
    assert rate.rate == 1.0 and not rate.measured  # another jump
    assert rate.update(0.06, 200.2) == pytest.approx(20.0)  # the first reading, 10 ms: 20x at once
    assert rate.update(0.08, 200.6) == pytest.approx(20.0)  # later ones over >= 50 ms (no reading yet)
    assert rate.update(0.12, 201.4) == pytest.approx(20.0)
    assert rate.update(0.18, 201.4) == pytest.approx(18.0)  # no /clock meanwhile: a slow decay
    for k in range(4, 200):
        rate.update(k * 0.06, 201.4)  # paused clock
    assert rate.rate == 1.0


class _JumpingStream(AnimationStream):
    """A faulty planner: from t = 0.5 s on its points jump by 0.2 rad on one joint."""

    def next_points(self, now: float, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        times, positions, velocities = super().next_points(now, n)
        positions = positions.copy()
        positions[times >= 0.5, 0] += 0.2
        return times, positions, velocities


def test_a_point_that_would_violate_a_limit_is_never_sent() -> None:
    config = PlannerConfig(point_period=DT)
    safe = SafeStream(lambda t, q: _JumpingStream(LIBRARIES[0], CHARACTER, None, config, t, q), CHARACTER.limits, DT,
                      11, 0.0, CHARACTER.rest_pose)
    sent_times = []
    for k in range(60):
        chunk = safe.next_chunk((k + 1) * DT)
        if chunk is not None:
            sent_times.extend(chunk.times[: chunk.planned].tolist())  # the braking tail is not the plan
    assert max(sent_times) < 0.5 - 1e-9, "a point of the jump was sent"
    assert safe.rejected_points > 0 and any("velocity" in p for p in safe.last_problems)


# ---- horizons --------------------------------------------------------------------------------------
GOOD = np.tile([0.6, -0.5, -2.0, 1.0, -1.0], (9, 1))


@pytest.mark.parametrize("change, field, problem", [
    (dict(means=np.zeros((0, 5))), "mean", "empty"),
    (dict(means=np.where(np.eye(9, 5) > 0, np.nan, GOOD)), "mean", "not_finite"),
    (dict(means=GOOD[:, :4]), "mean", "shape"),
    (dict(stddevs=np.ones((8, 5))), "stddev", "shape"),
    (dict(stddevs=-np.ones((9, 5))), "stddev", "not_finite"),
    (dict(step_period=-1 / 3), "step_period", "not_positive"),
    (dict(step_period=0.0), "step_period", "not_positive"),
    (dict(first_step_time=-100.0), "first_step_stamp", "stale"),
    (dict(first_step_time=100.0), "first_step_stamp", "future"),
    (dict(first_step_time=math.inf), "first_step_stamp", "not_finite"),
])
def test_bad_horizons_are_rejected_naming_the_field(change: dict[str, object], field: str, problem: str) -> None:
    arguments: dict[str, object] = dict(means=GOOD, stddevs=np.ones((9, 5)), first_step_time=0.0,
                                        step_period=1 / 3, now=0.0, limits=HorizonLimits(2.0, 2.0))
    arguments.update(change)
    with pytest.raises(HorizonRejected, match=f"horizon.{field}") as error:
        validate_horizon(**arguments)  # type: ignore[arg-type]
    assert error.value.field == field
    # the node throttles warnings per key: an empty horizon must not hide a NaN one behind its warning
    assert error.value.key == f"{field}.{problem}"


def test_a_horizon_of_the_other_parameter_reading_is_rejected_naming_both() -> None:
    from motion_planner.trajectory_stream import check_parameter_reading

    with pytest.raises(HorizonRejected, match=r"'printed' reading.*'magnitude' reading") as caught:
        check_parameter_reading("printed", "magnitude")
    assert caught.value.field == "parameter_reading"
    for horizon, library in (("magnitude", "magnitude"), ("", "magnitude"), ("printed", "")):
        check_parameter_reading(horizon, library)  # same, or not stated by one side: accepted


def test_good_horizon_passes_and_warnings_are_throttled_per_field() -> None:
    means, stddevs = validate_horizon(GOOD, np.ones((9, 5)), -1.0, 1 / 3, now=0.0)
    assert means.shape == stddevs.shape == (9, 5)
    shown: list[str] = []
    warnings = ThrottledWarnings(5.0, shown.append)
    assert warnings.warn("mean", "bad mean", 0.0)
    assert not warnings.warn("mean", "bad mean", 1.0)
    assert warnings.warn("stddev", "bad stddev", 1.0)  # another field is not held back
    assert warnings.warn("mean", "bad mean", 5.0)
    assert shown == ["bad mean", "bad stddev", "bad mean (1 more like it since the last warning)"]


def test_executed_trajectory_replaces_the_future() -> None:
    merged = ExecutedTrajectory()
    merged.merge(np.array([0.0, 0.1, 0.2, 0.3]), np.arange(4.0)[:, None])
    merged.merge(np.array([0.2, 0.3, 0.4]), np.array([[9.0], [9.0], [9.0]]))
    times, positions = merged.arrays()
    assert times.tolist() == [0.0, 0.1, 0.2, 0.3, 0.4]
    assert positions[:, 0].tolist() == [0.0, 1.0, 9.0, 9.0, 9.0]
    assert merged.before(0.2) == (0.1, pytest.approx(np.array([1.0])))


def test_every_chunk_ends_at_rest_with_a_braking_tail_within_the_limits() -> None:
    """If no further message came, the receiver would decelerate to rest at the acceleration limit: the
    last point of every chunk has velocity exactly 0 (a stock joint_trajectory_controller requires it)."""
    library = LIBRARIES[1]
    safe = make_safe_stream(library)
    means = np.tile(np.quantile(library.parameters, 0.9, axis=0), (30, 1))
    safe.update_horizon(means, np.full_like(means, 0.1), 0.0, 1 / 3)
    moving_tails = 0
    for k in range(300):
        now = (k + 1) * DT
        chunk = safe.next_chunk(now)
        assert chunk is not None
        assert np.all(chunk.velocities[-1] == 0.0)
        rows = np.vstack([chunk.positions[chunk.planned - 1], chunk.positions[chunk.planned:]])
        assert not check_trajectory(CHARACTER.limits, rows, DT, chunk.velocities[chunk.planned - 1])
        moving_tails += len(chunk.times) > chunk.planned
        safe.prepare(now)
    assert moving_tails > 100, "the test needs a moving stream"


def _lively_run(seconds: float) -> tuple[SafeStream, Run]:
    """A stream driven for ``seconds`` by horizons asking for the library's liveliest motion."""
    library = LIBRARIES[1]
    safe = make_safe_stream(library)
    run = Run(safe, SafetySupervisor(5.0, 5.0))
    means = np.tile(np.quantile(library.parameters, 0.95, axis=0), (30, 1))
    safe.update_horizon(means, np.full_like(means, 0.1), 0.0, 1 / 3)
    for k in range(round(seconds / DT)):
        run.supervisor.on_horizon((k + 1) * DT)
        run.tick((k + 1) * DT)
    return safe, run


def test_a_stall_shorter_than_the_tail_restarts_from_the_moving_tail_state() -> None:
    safe, run = _lively_run(1.5)
    speed_at_stall = np.abs(safe.receiver_state(1.5 + 0.12)[1]).max()
    run.tick(1.5 + 0.13)  # the node did not run for 0.13 s: the receiver is inside the braking tail
    assert safe.stalls == 1 and speed_at_stall > 0
    run.check(CHARACTER.limits, CHARACTER.rest_pose)  # no jump in position, velocity or acceleration


def test_closed_loop_deviation_tolerates_servo_lag_and_restart_follows_the_measured_state() -> None:
    safe, _ = _lively_run(2.0)
    now = 2.0
    lagging = safe.receiver_state(now - 0.05)[0]  # a servo 50 ms behind its setpoint
    assert safe.deviation(now, lagging, lag_s=0.1)[0] < 1e-9
    assert safe.deviation(now, lagging, lag_s=0.0)[0] > 0
    stuck = safe.receiver_state(1.0)[0]  # an arm that stopped following a second ago
    off, joint = safe.deviation(now, stuck, lag_s=0.1)
    assert off > 0.05 and 0 <= joint < len(CHARACTER.joint_names)
    safe.restart_from(now - DT, stuck, np.zeros_like(stuck))
    chunk = safe.next_chunk(now)
    assert chunk is not None and chunk.times[0] == pytest.approx(now)
    rows = np.vstack([stuck, chunk.positions])
    assert not check_trajectory(CHARACTER.limits, rows, DT, np.zeros_like(stuck))
    assert safe.deviation(now, stuck, lag_s=0.1)[0] < 1e-9  # the plan is where the arm is


def test_a_restart_at_the_grid_time_keeps_one_point_per_period_across_the_splice() -> None:
    """The closed loop re-plans at a timer tick, which need not fall on the points' grid: restarting at
    ``grid_time`` keeps the receiver's points ``point_period`` apart."""
    safe, _ = _lively_run(2.0)
    sent = safe.receiver.window(1.0, 2.0)[0]
    now = 2.0 + 0.37 * DT  # a late timer tick
    restart = safe.grid_time(now)
    assert restart <= now and now - restart < DT
    assert np.allclose(np.diff(np.append(sent[sent < restart - 1e-9], restart)), DT)
    q, v = safe.receiver_state(restart)
    safe.restart_from(restart, q, v)
    chunk = safe.next_chunk(now)
    assert chunk is not None
    times = np.concatenate([sent[sent <= restart + 1e-9], chunk.times[:chunk.planned]])
    assert np.allclose(np.diff(times), DT)


def test_receiver_state_before_the_first_point_is_the_start_state() -> None:
    """A joint state stamped before the stream started (a slow simulator): the receiver held the start pose."""
    safe = make_safe_stream(LIBRARIES[0], start=5.0)
    q, v = safe.receiver_state(4.0)
    np.testing.assert_array_equal(q, CHARACTER.rest_pose)
    assert np.all(v == 0.0)
    assert safe.deviation(4.0, CHARACTER.rest_pose, 0.1)[0] == 0.0


def test_closed_loop_replans_once_per_lag_from_an_arm_that_stopped_following() -> None:
    safe, _ = _lively_run(2.0)
    loop = ClosedLoop(tolerance_rad=0.1, lag_s=0.1, period_s=DT)
    now = 2.0
    loop.measure(now, safe.receiver_state(now - 0.05)[0], np.zeros(len(CHARACTER.joint_names)))
    assert loop.update(safe, now) is None  # 50 ms behind: servo lag, on the plan
    stuck = safe.receiver_state(1.0)[0]
    loop.measure(now, stuck, np.zeros_like(stuck))
    replan = loop.update(safe, now)
    assert replan is not None and replan.off_rad > 0.1 and loop.replans == 1
    chunk = safe.next_chunk(now + DT)
    assert chunk is not None and np.abs(chunk.positions[0] - stuck).max() < 0.05  # planned from where the arm is
    loop.measure(now + DT, stuck, np.zeros_like(stuck))
    assert loop.update(safe, now + DT) is None  # at most once per lag_s
    loop.measure(now - 1.0, stuck, np.zeros_like(stuck))
    assert loop.update(safe, now + 0.2) is None  # a stale measurement never drives a re-plan
    assert loop.stale_checks == 1  # and the summary counts it: a closed loop blind for long is worth knowing


def test_stream_clock_scales_the_look_ahead_only_under_a_fast_sim_clock() -> None:
    ros = StreamClock("ros", DT, 0.1)
    assert ros.ready(0.0) and not ros.catches_up and ros.lookahead_s() == 0.1 and ros.timer_period_s == DT
    lockstep = StreamClock("lockstep", DT, 0.1)
    assert lockstep.catches_up and lockstep.timer_period_s == 0.1 and lockstep.lookahead_s() == 0.1
    sim = StreamClock("sim", DT, 0.1)
    assert not sim.ready(0.0)  # the first look-ahead needs the clock's rate
    sim.on_clock(0.0, 50 * 10**9)
    assert not sim.ready(0.1) and sim.ready(0.6)  # a clock standing still since its first message
    sim.on_clock(0.1, 51 * 10**9)  # 10 s of sim time per wall second
    assert sim.ready(0.1) and sim.lookahead_s() == pytest.approx(1.0)
    limits = sim.horizon_limits(HorizonLimits(2.0, 2.0))
    assert limits.max_age_s == pytest.approx(20.0)
    # the stream starts at the clock's start, at most one look-ahead back
    assert sim.start_time(now=5.0, epoch_ns=49 * 10**9) == pytest.approx(4.0)


def test_a_restart_moving_toward_a_position_limit_is_planned_without_withheld_points() -> None:
    """The closed loop restarts from a measured state extrapolated to now: a joint 0.03 rad from its lower
    limit moving toward it at 2.8 rad/s cannot stop there within its acceleration limit. The restart takes the
    fastest speed it can still brake from, so the next points pass the limits check (nothing withheld, no
    stall) and what the receiver executes stays within every limit."""
    library = LIBRARIES[0]
    safe = make_safe_stream(library)
    run = Run(safe, SafetySupervisor(5.0, 5.0))
    means = np.tile(np.quantile(library.parameters, 0.6, axis=0), (9, 1))
    safe.update_horizon(means, np.full_like(means, 0.1), 0.0, 1 / 3)
    run.supervisor.on_horizon(0.0)
    now = 0.0
    for _ in range(50):
        now = round(now + DT, 9)
        run.tick(now)
    joint = CHARACTER.joint_names.index("right_wrist_z")
    restart = safe.grid_time(now)
    q, v = safe.receiver_state(restart)
    q[joint], v[joint] = CHARACTER.limits.lower[joint] + 0.03, -2.8
    assert 2.8 ** 2 / (2 * CHARACTER.limits.acceleration[joint]) > 0.03  # it cannot stop before the limit
    safe.restart_from(restart, q, v)
    for _ in range(30):
        now = round(now + DT, 9)
        run.tick(now)
    assert safe.rejected_points == 0, safe.last_problems
    assert safe.stalls == 0
    positions = run.executed.arrays()[1]
    assert np.all(positions[:, joint] >= CHARACTER.limits.lower[joint] - 1e-9)
