"""The planner node's wiring: parameter checks, the trajectory message, bad horizons over DDS, exit codes."""

from __future__ import annotations

import math
import os
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from ros_test_utils import check_streamed_points, start_node, stop_node

rclpy = pytest.importorskip("rclpy")
from rclpy.node import Node  # noqa: E402
from rclpy.qos import QoSProfile, ReliabilityPolicy  # noqa: E402
from trajectory_msgs.msg import JointTrajectory  # noqa: E402

from gesture_interfaces.msg import MotionHorizon, MotionParameters  # noqa: E402
from gesture_ros.parameters import ParameterError  # noqa: E402
from motion_planner.node_parameters import PARAMETERS  # noqa: E402
from motion_planner.ros_messages import trajectory_message  # noqa: E402
from motion_planner.segment_library import PARAMETER_NAMES, SegmentLibrary  # noqa: E402
from motion_planner.trajectory_stream import Chunk  # noqa: E402
from motion_planner.watchdog import SafetyMode  # noqa: E402


@pytest.mark.parametrize("name, value, text", [
    ("stream_rate_hz", 20.0, "stream_rate_hz"),
    ("lookahead_s", 0.001, "lookahead_s"),
    ("output_mode", "service", "output_mode"),
    ("watchdog_timeout_s", 0.0, "watchdog_timeout_s"),
    ("velocity_scale", 1.5, "velocity_scale"),
    ("library_path", "/nonexistent/library.npz", "library_path"),
    ("limits_path", __file__, "urdf_path"),
    ("idle_mode", "dance", "idle_mode"),
    ("model_path", "/nonexistent/model.npz", "model_path"),
    ("horizon_scale_matching", "histogram", "horizon_scale_matching"),
    ("silence_settle_s", 0.0, "silence_settle_s"),
    ("silence_hold_s", -0.1, "silence_hold_s"),
    ("recent_window", -1, "recent_window"),
    ("emphasis_threshold", -0.5, "emphasis_threshold"),
    ("joint_states_timeout_s", 0.095, r"joint_states_timeout_s.*lookahead_s minus one stream period \(0.09 s"),
])
def test_bad_parameters_are_named(name: str, value: Any, text: str) -> None:
    values = PARAMETERS.defaults()
    values[name] = value
    with pytest.raises(ParameterError, match=text):
        PARAMETERS.check(values)


def test_lockstep_without_sim_time_is_refused_naming_both(make_library: Any) -> None:
    from motion_planner.joint_map import load_joint_map
    from motion_planner.node_parameters import stream_session

    values = {**PARAMETERS.defaults(), "lockstep": True}
    with pytest.raises(ParameterError, match=r"'lockstep'.*use_sim_time"):
        stream_session(values, make_library(0), load_joint_map("character"), False, lambda key, text, now: None)


def test_defaults_pass_and_match_the_config_file(repo_root: Path) -> None:
    import yaml

    PARAMETERS.check(PARAMETERS.defaults())
    documented = yaml.safe_load((repo_root / "config" / "motion_planner.yaml").read_text())
    assert documented["motion_planner"]["ros__parameters"] == PARAMETERS.defaults()


def test_speech_behaviour_parameters_reach_the_planner_config() -> None:
    from motion_planner.node_parameters import planner_config
    from motion_planner.planner import PlannerConfig

    defaults = planner_config(PARAMETERS.defaults())
    reference = PlannerConfig()
    names = ("silence_hold_s", "silence_settle_s", "silence_rest_speed_rad_s", "emphasis_threshold", "recent_window",
             "recent_weight", "stroke_weight")
    assert {n: getattr(defaults, n) for n in names} == {n: getattr(reference, n) for n in names}
    values = {**PARAMETERS.defaults(), "silence_hold_s": 0.2, "silence_settle_s": 1.5, "silence_rest_speed_rad_s": 1.0,
              "emphasis_threshold": 0.0, "recent_window": 3, "recent_weight": 2.5, "stroke_weight": 4.0}
    PARAMETERS.check(values)
    config = planner_config(values)
    assert (config.silence_hold_s, config.silence_settle_s, config.silence_rest_speed_rad_s) == (0.2, 1.5, 1.0)
    assert config.emphasis_threshold is None  # 0 turns strokes on emphasis off
    assert (config.recent_window, config.recent_weight, config.stroke_weight) == (3, 2.5, 4.0)


def test_the_real_arm_overlay_names_known_parameters_with_valid_values(repo_root: Path) -> None:
    import yaml

    overlay = yaml.safe_load((repo_root / "config" / "motion_planner_real_arm.yaml").read_text())
    values = overlay["motion_planner"]["ros__parameters"]
    assert set(values) <= set(PARAMETERS.defaults()), set(values) - set(PARAMETERS.defaults())
    assert values["require_estop_release"] is True and values["deadman_timeout_s"] > 0
    PARAMETERS.check({**PARAMETERS.defaults(), **values})


def test_trajectory_message_stamps_the_first_point_and_keeps_the_values() -> None:
    times = np.array([2.0, 2.01, 2.02])
    positions = np.arange(6.0).reshape(3, 2)
    chunk = Chunk(times, positions, positions * 0.5, SafetyMode.RUNNING, len(times))
    epoch_ns = 1_700_000_000 * 1_000_000_000 + 5
    message = trajectory_message(chunk, ("a", "b"), epoch_ns)
    assert message.header.stamp.sec * 1_000_000_000 + message.header.stamp.nanosec == epoch_ns + 2_000_000_000
    assert [p.time_from_start.nanosec for p in message.points] == [0, 10_000_000, 20_000_000]
    assert message.points[2].positions.tolist() == [4.0, 5.0]
    assert message.points[1].velocities.tolist() == [1.0, 1.5]
    assert message.joint_names == ["a", "b"]


# ---- the running node --------------------------------------------------------------------------------
def _horizon(stamp_ns: int, means: np.ndarray, stddevs: np.ndarray, period_s: float = 1 / 3) -> MotionHorizon:
    message = MotionHorizon()
    message.header.stamp.sec, message.header.stamp.nanosec = divmod(stamp_ns, 1_000_000_000)
    message.first_step_stamp = message.header.stamp
    sec, nanosec = divmod(round(period_s * 1e9), 1_000_000_000)
    message.step_period.sec, message.step_period.nanosec = int(sec), int(nanosec)
    message.mean = [MotionParameters(**dict(zip(PARAMETER_NAMES, map(float, row), strict=True))) for row in means]
    message.stddev = [MotionParameters(**dict(zip(PARAMETER_NAMES, map(float, row), strict=True))) for row in stddevs]
    return message


@pytest.mark.ros
@pytest.mark.slow
def test_bad_horizons_are_dropped_with_a_warning_naming_the_field(genea_library: SegmentLibrary,
                                                                  tmp_path: Path) -> None:
    library_path = genea_library.save(tmp_path / "genea.npz")
    planner = start_node("motion_planner.planner_node", f"library_path:={library_path}",
                         "initial_state_timeout_s:=0.0", "warn_interval_s:=60.0")
    rclpy.init()
    node = Node("bad_horizon_sender")
    received: list[JointTrajectory] = []
    reliable = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
    node.create_subscription(JointTrajectory, "joint_trajectory", received.append, reliable)
    publisher = node.create_publisher(MotionHorizon, "horizon", reliable)
    try:
        deadline = time.monotonic() + 30.0
        while not received and time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.01)
        assert received, "no stream from the planner"
        while publisher.get_subscription_count() == 0 and time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.01)
        good = np.tile(np.median(genea_library.parameters, axis=0), (9, 1))
        now_ns = node.get_clock().now().nanoseconds
        nan = good.copy()
        nan[3, 1] = math.nan
        bad = [
            _horizon(now_ns, good[:0], good[:0]),  # empty
            _horizon(now_ns, nan, np.ones_like(good)),  # NaN
            _horizon(now_ns, good, np.ones((8, 5))),  # mean/stddev lengths differ
            _horizon(now_ns - 600 * 1_000_000_000, good, np.ones_like(good)),  # stamp 10 min in the past
            _horizon(now_ns, good, np.ones_like(good), period_s=-0.5),  # negative step period
            _horizon(now_ns, good, np.ones_like(good)),  # the other section-3.3 reading than the library's
        ]
        bad[-1].parameter_reading = "printed"
        assert genea_library.metadata["reading"] == "magnitude"
        # a good horizon first: a message published as the planner's side of the match is still being made can
        # be lost
        primer = _horizon(now_ns, good, np.ones_like(good))
        for message in ([primer, *bad]) * 3:  # repeated: one warning per field
            publisher.publish(message)
        # 50 more messages (0.5 s at 100 Hz): a starved test process takes longer to receive them, so it
        # listens up to 20 s (a stream stopped by the bad horizons sends none)
        count = len(received)
        end = time.monotonic() + 20.0
        while len(received) - count <= 50 and time.monotonic() < end:
            rclpy.spin_once(node, timeout_sec=0.01)
        assert len(received) - count > 50, "the stream stopped after bad horizons"
        assert planner.poll() is None, "the planner died on bad horizons"
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
        code, output = stop_node(planner)
    assert code == 0 and "Traceback" not in output, output
    warnings = [line for line in output.splitlines() if "dropped horizon" in line]
    for field in ("horizon.mean: empty", "horizon.mean: step 3 log_velocity is nan", "horizon.stddev",
                  "horizon.first_step_stamp", "horizon.step_period",
                  "horizon.parameter_reading: the horizon's parameters follow the 'printed' reading"):
        assert any(field in line for line in warnings), f"no warning naming {field!r}:\n{output}"
    # throttled per field and kind of problem: an empty mean and a NaN one are each shown once (one does not
    # hide the other), and the repeats are counted, not shown
    assert len([w for w in warnings if "horizon.mean: empty" in w]) == 1, output
    assert len([w for w in warnings if "horizon.mean: step" in w]) == 1, output
    assert len([w for w in warnings if "horizon.stddev" in w]) == 1, output


@pytest.mark.ros
def test_a_bad_parameter_stops_the_node_with_status_2() -> None:
    result = subprocess.run(
        [sys.executable, "-m", "motion_planner.planner_node", "--ros-args", "-p", "stream_rate_hz:=10.0"],
        env=os.environ.copy(), capture_output=True, text=True, timeout=60)
    assert result.returncode == 2
    assert "stream_rate_hz" in result.stderr and "Traceback" not in result.stderr


@pytest.mark.ros
def test_quantile_matching_without_a_model_distribution_stops_the_node_with_status_2(tmp_path: Path) -> None:
    import json

    old_model = tmp_path / "old_model.npz"
    with open(old_model, "wb") as handle:  # a model file from before models stored their distribution
        np.savez(handle, __metadata__=np.array(json.dumps({"format_version": 1, "settings": {}})))
    result = subprocess.run(
        [sys.executable, "-m", "motion_planner.planner_node", "--ros-args", "-p", f"model_path:={old_model}",
         "-p", "horizon_scale_matching:=quantile"],
        env=os.environ.copy(), capture_output=True, text=True, timeout=120)
    assert result.returncode == 2, result.stderr
    assert "stores no parameter distribution" in result.stderr and "Traceback" not in result.stderr


@pytest.mark.ros
@pytest.mark.slow
def test_arm6_joint_map_streams_the_arm_within_its_own_limits(genea_library: SegmentLibrary, tmp_path: Path) -> None:
    from motion_planner.joint_map import load_joint_map
    from motion_planner.trajectory_stream import ExecutedTrajectory

    arm = load_joint_map("arm6")
    library_path = genea_library.save(tmp_path / "genea.npz")
    planner = start_node("motion_planner.planner_node", f"library_path:={library_path}", "joint_map:=arm6",
                         "initial_state_timeout_s:=0.0", "lookahead_s:=0.3")
    rclpy.init()
    node = Node("arm6_listener")
    received: list[JointTrajectory] = []
    node.create_subscription(JointTrajectory, "joint_trajectory", received.append,
                             QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE))
    try:
        deadline = time.monotonic() + 30.0
        while len(received) < 200 and time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.01)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
        code, output = stop_node(planner)
    assert code == 0 and "Traceback" not in output, output
    assert len(received) >= 200, output
    assert all(tuple(m.joint_names) == arm.joint_names for m in received)
    merged = ExecutedTrajectory()
    for message in received:
        t0 = (message.header.stamp.sec - received[0].header.stamp.sec) + message.header.stamp.nanosec * 1e-9
        merged.merge(np.array([t0 + p.time_from_start.nanosec * 1e-9 for p in message.points]),
                     np.array([p.positions for p in message.points]))
    times, positions = merged.arrays()
    # the first messages may go out before this subscriber is matched: start from the first one received
    check_streamed_points(times, positions, arm.limits, 0.01)
    assert np.ptp(positions, axis=0).max() > 0.05, "the arm does not move"


def test_default_library_is_synthetic_seeded_and_cached(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from motion_planner import default_library

    monkeypatch.setenv("GESTURE_ROOT", str(tmp_path))  # the cache goes under it (the URDF comes from the ament index)
    first = default_library.load_default_library(seed=3, minutes=1.0)
    path = default_library.default_library_path(seed=3, minutes=1.0)
    assert path.is_file() and path.is_relative_to(tmp_path)
    assert first.metadata["synthetic"] is True and first.n_segments > 10
    again = default_library.load_default_library(seed=3, minutes=1.0)  # from the cache
    np.testing.assert_array_equal(again.parameters, first.parameters)
    rebuilt = default_library.build_synthetic_library(seed=3, minutes=1.0)  # same seed: same library
    np.testing.assert_allclose(rebuilt.parameters, first.parameters)
    assert {"left_shoulder", "right_elbow", "neck"} <= set(first.joint_names)


@pytest.mark.ros
@pytest.mark.slow
def _last_point_s(message: JointTrajectory) -> float:
    last = message.points[-1].time_from_start
    return message.header.stamp.sec + message.header.stamp.nanosec * 1e-9 + last.sec + last.nanosec * 1e-9


def test_sim_time_streams_one_point_per_period_of_a_fast_clock(genea_library: SegmentLibrary, tmp_path: Path) -> None:
    """use_sim_time under a 5x /clock (a fast replay): every 10 ms of sim time gets its point, without a
    hole, in far fewer messages than sim periods (the node plans by sim time, not per /clock tick).

    lookahead_s 1 s: the node sends up to 4 s of sim time ahead (its 400-point cap), 0.8 s of wall time at
    5x, so a shorter starvation of the node on a loaded CI machine is no stall (a longer one is a genuine
    stall, which the node answers by holding and restarting from rest: a hole). At 10x that margin was
    0.4 s, and a node sharing a core with two busy processes missed it in 2 of 3 runs; how fast a replay the
    node keeps up with is bench/bench_replay_throughput.py's question."""
    from rosgraph_msgs.msg import Clock

    from gesture_motion.limits import check_trajectory
    from motion_planner.joint_map import load_joint_map
    from motion_planner.trajectory_stream import ExecutedTrajectory

    arm = load_joint_map("arm6")
    library_path = genea_library.save(tmp_path / "genea.npz")
    planner = start_node("motion_planner.planner_node", f"library_path:={library_path}", "joint_map:=arm6",
                         "initial_state_timeout_s:=0.0", "lookahead_s:=1.0", "use_sim_time:=true")
    rclpy.init()
    node = Node("sim_clock_source")
    received: list[JointTrajectory] = []
    node.create_subscription(JointTrajectory, "joint_trajectory", received.append,
                             QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE))
    clock = node.create_publisher(Clock, "/clock", QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))
    rate, sim_start = 5.0, 1000.0

    def publish(sim_s: float) -> None:
        message = Clock()
        message.clock.sec, message.clock.nanosec = int(sim_s), round((sim_s % 1.0) * 1e9) % 1_000_000_000
        clock.publish(message)

    try:
        deadline = time.monotonic() + 30.0
        # both /clock subscriptions (the node's time source, and its clock-rate one made last in __init__)
        while clock.get_subscription_count() < 2 and time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.01)
        end = time.monotonic() + 1.0  # the node enters its executor
        while time.monotonic() < end:
            rclpy.spin_once(node, timeout_sec=0.01)
        # 20 s of sim time at up to 5x the wall clock. The clock never runs past what the node has sent
        # (the last point received, less 0.5 s), and a starved test process slows it down instead of making
        # it jump (at most 0.1 s of sim time per message): on a busy machine the clock waits for the node, as
        # a player that fell behind would, instead of running past its look-ahead (a genuine stall, which
        # the node answers by holding and restarting from rest, is the stall tests' subject).
        sim_s, last_wall = sim_start, time.monotonic()
        deadline = last_wall + 120.0
        while sim_s < sim_start + 20.0 and time.monotonic() < deadline:
            now = time.monotonic()
            sent_until = _last_point_s(received[-1]) if received else sim_start + 0.5
            sim_s = min(sim_s + min((now - last_wall) * rate, 0.1), sim_start + 20.0, max(sim_s, sent_until - 0.5))
            last_wall = now
            publish(sim_s)
            rclpy.spin_once(node, timeout_sec=0.005)
        end = time.monotonic() + 0.5
        while time.monotonic() < end:
            rclpy.spin_once(node, timeout_sec=0.01)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
        code, output = stop_node(planner)
    assert code == 0 and "Traceback" not in output, output
    assert "use_sim_time" in output
    merged = ExecutedTrajectory()
    for message in received:
        t0 = message.header.stamp.sec - sim_start + message.header.stamp.nanosec * 1e-9
        merged.merge(np.array([t0 + p.time_from_start.sec + p.time_from_start.nanosec * 1e-9 for p in message.points]),
                     np.array([p.positions for p in message.points]))
    times, positions = merged.arrays()
    assert times.size and times[-1] > 15.0, f"sim time covered: {times[-1] if times.size else None}\n{output}"
    gaps = np.flatnonzero(np.abs(np.diff(times) - 0.01) > 1e-5)
    assert gaps.size == 0, f"holes at {times[gaps]}: {np.diff(times)[gaps]}\n{output}"
    # a steady 100 Hz tick sends a message per 5 sim periods at 5x; a timer on the sim clock, one per period
    assert len(received) < 0.5 * times.size, "one message per sim period: the node ticks on the fast clock"
    first_velocity = (positions[1] - positions[0]) / 0.01
    assert not check_trajectory(arm.limits, positions, 0.01, first_velocity, tolerance=1e-6)
    assert np.ptp(positions, axis=0).max() > 0.05, "the arm does not move"
