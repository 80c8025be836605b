"""The planner's block path (AnimationStream._plan_block: the desired animation's side vectorised over a run
of points) plans exactly the floats of the point-by-point path, under every kind of call the node makes:
per-period chunks, sim-time catch-up chunks, e-stops, watchdog holds and rests, stalls, rest idle mode."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest
from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import strategies as st

from motion_planner.joint_map import load_joint_map
from motion_planner.planner import AnimationStream, PlannerConfig
from motion_planner.segment_library import SegmentLibrary
from motion_planner.trajectory_stream import SafeStream
from motion_planner.watchdog import SafetySupervisor

DT = 0.01
CHARACTER = load_joint_map("character")
LIBRARIES: dict[int, SegmentLibrary] = {}


@pytest.fixture(autouse=True)
def _libraries(make_library: Callable[..., SegmentLibrary]) -> None:
    for seed in range(2):
        if seed not in LIBRARIES:
            LIBRARIES[seed] = make_library(seed, n_takes=2, frames_per_take=240, amplitude=0.9)


def drive(library: SegmentLibrary, vectorised: bool, config: PlannerConfig, rows: np.ndarray, period: float,
          plan: list[tuple[str, int]], sim_lookahead: float | None) -> tuple[list[np.ndarray], AnimationStream]:
    """The node's tick sequence (as in test_stream_safety's Run); returns every chunk sent, flattened."""

    def make(start_time: float, positions: np.ndarray) -> AnimationStream:
        stream = AnimationStream(library, CHARACTER, None, config, start_time, positions)
        stream.vectorised = vectorised
        return stream

    safe = SafeStream(make, CHARACTER.limits, DT, 11, 0.0, CHARACTER.rest_pose)
    supervisor = SafetySupervisor(0.3, 0.4)
    sent: list[np.ndarray] = []
    now = 0.0
    for kind, ticks in plan:
        if kind == "estop":
            supervisor.on_estop(True, now)
        elif kind == "release":
            supervisor.on_estop(False, now)
        elif kind == "stall":
            now += 0.05 + ticks * DT
        for k in range(ticks):
            now += DT
            if kind == "horizon" and k % 33 == 0:
                safe.update_horizon(rows, np.full_like(rows, 0.5), now, period)
                supervisor.on_horizon(now)
            safe.set_mode(supervisor.update(now), now)
            safe.recover_if_stalled(now)
            chunk = safe.next_chunk(now) if sim_lookahead is None else safe.catch_up_chunk(now, sim_lookahead)
            if chunk is not None:
                sent.append(np.column_stack([chunk.times, chunk.positions, chunk.velocities]))
            if sim_lookahead is None:
                safe.prepare(now)
    return sent, safe.stream


@pytest.mark.slow
@settings(max_examples=15, deadline=None, phases=[Phase.explicit, Phase.reuse, Phase.generate],
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(seed=st.integers(0, 1),
       rows=st.lists(st.tuples(st.floats(0.05, 3.0), *[st.floats(-6.0, 4.0)] * 4), min_size=1, max_size=12),
       period=st.floats(0.1, 1.0),
       plan=st.lists(st.tuples(st.sampled_from(["horizon", "estop", "release", "gap", "stall"]),
                               st.integers(1, 120)), min_size=3, max_size=8),
       sim_lookahead=st.sampled_from([None, 0.1, 0.5, 2.0]),
       idle_mode=st.sampled_from(["low_energy", "rest"]),
       blend_space=st.sampled_from(["heading", "pelvis", "world"]))
def test_block_path_equals_the_point_by_point_path(seed: int, rows: list[tuple[float, ...]], period: float,
                                                   plan: list[tuple[str, int]], sim_lookahead: float | None,
                                                   idle_mode: str, blend_space: str) -> None:
    config = PlannerConfig(point_period=DT, idle_speed_rad_s=0.5, idle_mode=idle_mode, blend_space=blend_space)
    means = np.array(rows, dtype=float)
    reference, _ = drive(LIBRARIES[seed], False, config, means, period, plan, sim_lookahead)
    block, stream = drive(LIBRARIES[seed], True, config, means, period, plan, sim_lookahead)
    assert stream.vectorised
    assert len(block) == len(reference)
    for k, (got, expected) in enumerate(zip(block, reference, strict=True)):
        assert got.shape == expected.shape, f"chunk {k}"
        assert np.array_equal(got, expected), f"chunk {k}: max |difference| {np.abs(got - expected).max()}"


@pytest.mark.slow
def test_block_path_equals_the_point_by_point_path_on_long_catch_up_chunks() -> None:
    """A 20x replay's chunks (200 points of look-ahead, 20 new per tick) without caps and with them."""
    means = np.tile(np.quantile(LIBRARIES[0].parameters, 0.8, axis=0), (9, 1))
    plan = [("horizon", 200), ("gap", 60), ("horizon", 80)]
    for caps in ({}, {"local_speed_cap": None, "joint_speed_cap": None}):
        config = PlannerConfig(point_period=DT, **caps)  # type: ignore[arg-type]
        reference, _ = drive(LIBRARIES[0], False, config, means, 1 / 3, plan, 2.0)
        block, _ = drive(LIBRARIES[0], True, config, means, 1 / 3, plan, 2.0)
        assert sum(len(c) for c in reference) > 400
        assert len(block) == len(reference)
        assert all(np.array_equal(a, b) for a, b in zip(block, reference, strict=True))


def test_next_points_since_returns_the_tail_of_the_same_plan() -> None:
    """``since`` only trims what comes back: the plan (and so every later point) is the one without it."""
    means = np.tile(np.median(LIBRARIES[1].parameters, axis=0), (9, 1))
    streams = [AnimationStream(LIBRARIES[1], CHARACTER, None, PlannerConfig(point_period=DT), 0.0) for _ in range(2)]
    for stream in streams:
        stream.update_horizon(means, np.zeros_like(means), 0.0, 1 / 3)
    full = streams[0].next_points(0.5, 120)
    tail = streams[1].next_points(0.5, 120, since=1.0)
    start = int(np.searchsorted(full[0], 1.0 - 1e-9))
    assert 0 < start < 120 and len(tail[0]) == 120 - start
    for got, expected in zip(tail, full, strict=True):
        assert np.array_equal(got, expected[start:])
    assert len(streams[1].next_points(0.5, 10, since=5.0)[0]) == 0  # nothing planned that late among 10
    assert np.array_equal(streams[0].next_points(2.0, 30)[1], streams[1].next_points(2.0, 30)[1])


def test_library_frames_of_a_block_are_those_of_world_at() -> None:
    from motion_planner.planner import library_worlds_at

    library = LIBRARIES[0]
    rng = np.random.default_rng(2)
    frames = [(int(rng.integers(library.n_segments)), float(offset))
              for offset in rng.uniform(-0.1, 1.5, 300)]
    frames += [(3, 0.0), (3, float(library.duration_s[3])), (3, 5 * library.frame_time)]  # ends, a stored frame
    expected = np.stack([library.world_at(index, offset) for index, offset in frames])
    assert np.array_equal(library_worlds_at(library, frames), expected)
