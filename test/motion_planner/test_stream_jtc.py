"""Every JointTrajectory the planner streams, checked with joint_trajectory_controller's own validation
(:mod:`motion_planner.jtc_conformance`, JTC's default parameters): the node's stream function (SafeStream +
SafetySupervisor, ROS-free) is driven for several seconds with horizons, an e-stop and its release, a
watchdog hold and a stall, on the ROS clock and in sim-time catch-up chunks, and each chunk is turned
into the message the node publishes (``ros_messages.trajectory_message``) and checked as received at
the time it was sent."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest

from motion_planner.joint_map import load_joint_map
from motion_planner.jtc_conformance import JtcParameters, check, trajectory_from_message
from motion_planner.planner import AnimationStream, PlannerConfig
from motion_planner.ros_messages import trajectory_message
from motion_planner.segment_library import SegmentLibrary
from motion_planner.trajectory_stream import SafeStream
from motion_planner.watchdog import SafetySupervisor

DT = 0.01
NS = 1_000_000_000
EPOCH_NS = 1_750_000_000 * NS  # the node's stream epoch: ROS time of stream time 0
CHARACTER = load_joint_map("character")
#: JTC with its defaults for the character's joints (the planner sends all of them)
JTC_DEFAULTS = JtcParameters(joints=tuple(CHARACTER.joint_names), command_interfaces=("position", "velocity"))


def stream_messages(library: SegmentLibrary, sim_lookahead_s: float | None) -> list[tuple[int, list[str]]]:
    """Drive the stream through a 7 s scenario; (receive time ns, JTC problems) of every message sent."""
    config = PlannerConfig(point_period=DT, idle_speed_rad_s=0.5)

    def make(start_time: float, positions: np.ndarray) -> AnimationStream:
        return AnimationStream(library, CHARACTER, None, config, start_time, positions)

    safe = SafeStream(make, CHARACTER.limits, DT, 11, 0.0, CHARACTER.rest_pose)
    supervisor = SafetySupervisor(0.3, 0.4)
    means = np.tile(np.quantile(library.parameters, 0.9, axis=0), (9, 1))
    checked: list[tuple[int, list[str]]] = []
    step = DT if sim_lookahead_s is None else 0.2  # sim time: one tick per 0.2 s of a fast /clock
    now = 0.0
    while now < 7.0:
        now = round(now + step, 9)
        if now == pytest.approx(4.0):
            now += 0.6  # the node did not run for 0.6 s: a stall longer than the look-ahead
        if now < 2.5 or 3.5 <= now < 5.5:  # horizons keep coming, except 2.5-3.5 s (the watchdog holds)
            safe.update_horizon(means, np.full_like(means, 0.1), now, 1 / 3)
            supervisor.on_horizon(now)
        if abs(now - 1.2) < step / 2:
            supervisor.on_estop(True, now)
        if abs(now - 1.8) < step / 2:
            supervisor.on_estop(False, now)
        safe.set_mode(supervisor.update(now), now)
        safe.recover_if_stalled(now)
        chunk = safe.next_chunk(now) if sim_lookahead_s is None else safe.catch_up_chunk(now, sim_lookahead_s)
        if chunk is not None:
            message = trajectory_message(chunk, CHARACTER.joint_names, EPOCH_NS)
            receive_ns = EPOCH_NS + round(now * NS)
            checked.append((receive_ns, check(trajectory_from_message(message), receive_ns, JTC_DEFAULTS)))
        if sim_lookahead_s is None:
            safe.prepare(now)
    assert safe.stalls >= 1 and safe.rejected_points == 0, safe.last_problems
    return checked


@pytest.fixture
def library(make_library: Callable[..., SegmentLibrary]) -> SegmentLibrary:
    return make_library(0, n_takes=2, frames_per_take=240, amplitude=0.9)  # 0.2 s to build


def _rejected(checked: list[tuple[int, list[str]]], keep: Callable[[str], bool]) -> list[str]:
    return [f"message {k}: {p}" for k, (_, problems) in enumerate(checked) for p in problems if keep(p)]


@pytest.mark.parametrize("sim_lookahead_s", [None, 0.5], ids=["ros_clock", "sim_time"])
def test_every_streamed_message_passes_jtc_with_default_parameters(library: SegmentLibrary,
                                                                   sim_lookahead_s: float | None) -> None:
    """Every message, the braking tail included, is one a stock JTC accepts (last velocity 0, names, sizes,
    increasing times, stamps not in the past)."""
    checked = stream_messages(library, sim_lookahead_s)
    assert len(checked) > 30
    bad = _rejected(checked, lambda p: True)
    rejected = sum(1 for _, problems in checked if problems)
    assert rejected == 0, f"JTC rejects {rejected} of {len(checked)} messages; first: {bad[:3]}"
