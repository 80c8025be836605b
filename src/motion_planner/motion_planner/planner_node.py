"""ROS 2 node ``motion_planner``: predicted motion-parameter horizons in, a safe joint-trajectory stream out.

Levine (2009), chapter 7: segments of a motion library are selected against the latest horizon
(section 7.2) and blended (section 7.4) by :class:`motion_planner.planner.AnimationStream`; this node
wires it to ROS and adds the robot-side safety (:mod:`motion_planner.watchdog`,
:mod:`motion_planner.trajectory_stream`; the README's safety model). Parameters: the table below
(``--help`` prints it) and ``config/motion_planner.yaml`` (every one documented there); a bad value stops
the node at start with a line naming it (exit status 2), and ``ros2 param set`` refuses it with the reason.

Topics (relative names; ``config/graph.yaml`` remaps them):

- in ``horizon`` (gesture_interfaces/MotionHorizon, reliable, depth 10): the latest one is kept. Bad
  horizons (empty, NaN, negative step period, mean/stddev of different lengths, stamps more than
  ``horizon_max_age_s`` in the past or ``horizon_max_lead_s`` in the future) are dropped with a warning
  naming the field, at most once per ``warn_interval_s`` per field.
- in ``estop`` (std_msgs/Bool, any publisher QoS: subscribed best-effort volatile and reliable
  transient-local): ``true`` stops at once (every joint decelerates at its acceleration limit), holds
  while true; ``false`` releases -- motion resumes with the next horizon received after the release. A
  starting planner holds until it has heard the state (``start_held_s``, ``require_estop_release``);
  ``estop_state_path`` keeps a latched stop across restarts.
- in ``deadman`` (std_msgs/Bool, any QoS) when ``deadman_timeout_s`` > 0: ``true`` at least that often,
  else brake and hold.
- in ``joint_states`` (sensor_msgs/JointState, best effort): the robot's pose at start (the stream
  starts from it, at rest; joints it lacks, or all of them after ``initial_state_timeout_s`` without a
  message, start from the joint map's rest pose), then the closed loop: the stream re-plans from the
  measured state when the arm is more than ``replan_tolerance_rad`` off.
- out ``joint_trajectory`` (trajectory_msgs/JointTrajectory, reliable, depth 10) when
  ``output_mode`` is ``topic``: every ``1 / stream_rate_hz`` seconds, the planned points from now to
  ``lookahead_s`` ahead (``header.stamp`` = time of the first point, ROS time; positions and
  velocities). Receivers must *replace the future* from the stamp on (the simulator does; so does
  ros2_control's joint_trajectory_controller on ``/<controller>/joint_trajectory`` -- remap to it).
  Under ``use_sim_time`` (a replay's ``/clock``, possibly many times real time) the points are one per
  ``1 / stream_rate_hz`` s of sim time, planned by sim time: a steady-clock timer every
  ``1 / stream_rate_hz`` s of wall time sends every point not sent yet (the ones the clock has passed
  too) up to ``lookahead_s`` x the clock's rate ahead (:class:`motion_planner.trajectory_stream.ClockRate`,
  :meth:`SafeStream.catch_up_chunk`); a stop, rest or stall restart replaces the future from its time.
  The watchdog, e-stop and horizon age/lead checks run on sim time (the tolerances scaled by the rate).
- action client ``follow_joint_trajectory`` (gesture_interfaces/action/FollowJointTrajectory) when
  ``output_mode`` is ``action``: the same chunk is sent as a new goal every period, each goal
  replacing the previous one (the server's replace-the-future policy; the simulator's server and
  joint_trajectory_controller both preempt). control_msgs has no pip wheel here, so the action is this
  project's field-compatible copy: against a real controller, swap the import for
  ``control_msgs.action.FollowJointTrajectory`` (same fields).
- out ``~/timing`` (std_msgs/Float64MultiArray) when ``publish_timing``: per stream period
  [callback start (CLOCK_MONOTONIC s), callback duration (s), horizon latency (s, NaN if none)] for
  ``bench/bench_planner_node.py``.

Safety on every point sent: the limits filter inside the stream, then
:func:`gesture_motion.limits.check_trajectory` against the URDF limits (position, velocity,
acceleration by finite differences continuing across messages); a failing point is never sent.
"""

from __future__ import annotations

import gc
import math
import os
import sys
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import rclpy
from rclpy.action import ActionClient
from rclpy.clock import Clock, ClockType
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from rosgraph_msgs.msg import Clock as ClockMessage
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool, Float64MultiArray
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from gesture_interfaces.action import FollowJointTrajectory
from gesture_interfaces.msg import MotionHorizon
from gesture_motion.limits import JointLimitArrays, LimitsError
from gesture_ros.main import run_node, say
from gesture_ros.parameters import Param, ParameterError, ParameterNode, ParameterTable
from gesture_ros.stamps import NS_PER_S, ns_to_time, seconds_to_duration
from gesture_ros.throttle import ThrottledWarnings
from motion_planner.joint_map import JointMap, JointMapError, load_joint_map
from motion_planner.planner import AnimationStream, PlannerConfig
from motion_planner.segment_library import PARAMETER_NAMES, LibraryFormatError, SegmentLibrary
from motion_planner.selection import HorizonError
from motion_planner.trajectory_stream import (
    Chunk,
    ClockRate,
    HorizonLimits,
    HorizonRejected,
    SafeStream,
    check_parameter_reading,
    validate_horizon,
)
from motion_planner.watchdog import SafetyMode, SafetySupervisor, read_latched_estop, write_latched_estop


def _check(p: Mapping[str, Any]) -> None:
    """Checks across parameters and of files (at start and on every set)."""
    if p["lookahead_s"] < 1.0 / p["stream_rate_hz"]:
        raise ParameterError(f"parameter 'lookahead_s': expected at least one stream period "
                             f"({1.0 / p['stream_rate_hz']:.4g} s), got {p['lookahead_s']!r}")
    for name in ("library_path", "urdf_path", "limits_path"):
        if p[name] and not Path(p[name]).is_file():
            raise ParameterError(f"parameter '{name}': file {p[name]!r} does not exist")
    if p["library_bvh_dir"] and not Path(p["library_bvh_dir"]).is_dir():
        raise ParameterError(f"parameter 'library_bvh_dir': folder {p['library_bvh_dir']!r} does not exist")
    if p["limits_path"] and not p["urdf_path"]:
        raise ParameterError("parameter 'limits_path': set, but 'urdf_path' is empty (they describe one robot)")


_POSITIVE = (1e-3, 1e6)
#: every parameter, documented once more with its reasons in config/motion_planner.yaml
PARAMETERS = ParameterTable(
    Param("library_path", str, "", ".npz motion library; empty: library_bvh_dir, else the synthetic default"),
    Param("library_bvh_dir", str, "", "build the library at start from every *.bvh in this folder"),
    Param("library_skeleton", str, "", "skeleton map of those BVH files (name or YAML); empty: detect per file"),
    Param("joint_map", str, "character", "\"character\", \"arm6\" or a joint-map YAML path"),
    Param("urdf_path", str, "", "target robot URDF whose limits every point respects; empty: the joint map's"),
    Param("limits_path", str, "", "acceleration-limit YAML beside urdf_path"),
    Param("output_mode", str, "topic", "JointTrajectory on a topic, or FollowJointTrajectory goals",
          choices=("topic", "action")),
    Param("stream_rate_hz", float, 100.0, "messages per second (points 1/rate apart)", unit="Hz",
          range=(50.0, 1000.0)),
    Param("lookahead_s", float, 0.1, "plan carried by each message before its braking tail", unit="s",
          range=_POSITIVE),
    Param("watchdog_timeout_s", float, 0.5, "no horizon this long (after the first): brake and hold", unit="s",
          range=_POSITIVE),
    Param("watchdog_hold_s", float, 2.0, "held this long without a horizon: to the rest pose", unit="s",
          range=_POSITIVE),
    Param("rest_speed_rad_s", float, 0.3, "per-joint speed toward the rest pose", unit="rad/s", range=_POSITIVE),
    Param("initial_state_timeout_s", float, 1.0, "wait this long for joint_states before starting from the rest "
          "pose", unit="s", range=(0.0, 1e6)),
    Param("horizon_max_age_s", float, 2.0, "drop horizons that ended longer ago", unit="s", range=_POSITIVE),
    Param("horizon_max_lead_s", float, 2.0, "drop horizons that start further ahead", unit="s", range=_POSITIVE),
    Param("idle_mode", str, "low_energy", "before the first horizon and when it ran out: calm segments or rest",
          choices=("low_energy", "rest")),
    Param("smoothness_weight", float, 1.0, "weight of the successor (smoothness) cost, section 7.2",
          range=(0.0, 1e6)),
    Param("parameter_weight", float, 1.0, "weight of the parameter cost, section 7.2", range=(0.0, 1e6)),
    Param("stochastic", bool, False, "section 8.1's stochastic selection among the best candidates"),
    Param("seed", int, 0, "seed of the stochastic selection", range=(0, 2**31 - 1)),
    Param("velocity_scale", float, 1.0, "plan with the velocity limits x this", range=(0.01, 1.0)),
    Param("acceleration_scale", float, 0.8, "plan with the acceleration limits x this", range=(0.01, 1.0)),
    Param("warn_interval_s", float, 5.0, "at most one warning per kind per interval", unit="s", range=_POSITIVE,
          read_only=False),
    Param("publish_timing", bool, False, "publish ~/timing for bench/bench_planner_node.py"),
    Param("start_held_s", float, 1.0, "hold still at start until the e-stop state is heard, at most this long",
          unit="s", range=(0.0, 1e6)),
    Param("require_estop_release", bool, False, "hold at start until an explicit e-stop false (real arms)"),
    Param("estop_state_path", str, "", "file that keeps a latched e-stop across restarts; empty: not kept"),
    Param("deadman_timeout_s", float, 0.0, "> 0: a true std_msgs/Bool on 'deadman' must arrive this often, else "
          "brake", unit="s", range=(0.0, 1e6)),
    Param("replan_tolerance_rad", float, 0.1, "closed loop: re-plan from joint_states when the arm is this far "
          "off; 0: off", unit="rad", range=(0.0, 10.0)),
    Param("replan_lag_s", float, 0.1, "a measured pose matching the plan this long ago is on the plan", unit="s",
          range=(0.0, 10.0)),
    checks=[_check],
)


def load_library(p: dict[str, Any]) -> SegmentLibrary:
    if p["library_path"]:
        return SegmentLibrary.load(p["library_path"])
    if p["library_bvh_dir"]:
        from motion_planner.segment_library import build_library_from_bvh

        files = sorted(Path(p["library_bvh_dir"]).glob("*.bvh"))
        if not files:
            raise ParameterError(f"parameter 'library_bvh_dir': expected *.bvh files in {p['library_bvh_dir']!r}, "
                             "found none")
        return build_library_from_bvh(files, skeleton=p["library_skeleton"] or None)
    from motion_planner.default_library import load_default_library

    return load_default_library()


def load_limits(p: dict[str, Any], joint_map: JointMap) -> JointLimitArrays:
    if not p["urdf_path"]:
        return joint_map.limits
    from gesture_motion.joint_limits import load_joint_limits

    table = load_joint_limits(p["urdf_path"], p["limits_path"] or None)
    return JointLimitArrays.from_joint_limits(table, joint_map.joint_names)


def trajectory_message(chunk: Chunk, joint_names: tuple[str, ...], epoch_ns: int) -> JointTrajectory:
    """A chunk as JointTrajectory: stamp = first point (ROS time), time_from_start relative to it."""
    message = JointTrajectory()
    first = float(chunk.times[0])
    message.header.stamp = ns_to_time(max(0, epoch_ns + round(first * NS_PER_S)))
    message.joint_names = list(joint_names)
    for t, q, v in zip(chunk.times, chunk.positions, chunk.velocities, strict=True):
        point = JointTrajectoryPoint()
        point.time_from_start = seconds_to_duration(max(0.0, float(t) - first))
        point.positions = q.tolist()
        point.velocities = v.tolist()
        message.points.append(point)
    return message


class MotionPlannerNode(ParameterNode):
    """Thin wiring of parameters, topics, the action client and the stream timer (see module docstring)."""

    def __init__(self) -> None:
        super().__init__("motion_planner", PARAMETERS)
        p = self.params
        started = time.perf_counter()
        self.library = load_library(p)
        self.library_reading = str(self.library.metadata.get("reading", ""))
        self.joint_map = load_joint_map(p["joint_map"])
        self.joint_map.check_library_joints(self.library.joint_names)
        self.limits = load_limits(p, self.joint_map)
        self.period_s = 1.0 / float(p["stream_rate_hz"])
        self.config = PlannerConfig(
            point_period=self.period_s, idle_mode=p["idle_mode"], smoothness_weight=float(p["smoothness_weight"]),
            parameter_weight=float(p["parameter_weight"]), stochastic=bool(p["stochastic"]), seed=int(p["seed"]),
            velocity_scale=float(p["velocity_scale"]), acceleration_scale=float(p["acceleration_scale"]),
            idle_speed_rad_s=float(p["rest_speed_rad_s"]))
        # built now, not when the stream starts (40-170 ms of library summaries): under use_sim_time the
        # stream starts when the replay's /clock does, and a fast clock would run past it meanwhile
        self._prebuilt: AnimationStream | None = AnimationStream(
            self.library, self.joint_map, self.limits, self.config, 0.0, self.joint_map.rest_pose)
        self.points_per_chunk = round(float(p["lookahead_s"]) / self.period_s) + 1
        self.horizon_limits = HorizonLimits(float(p["horizon_max_age_s"]), float(p["horizon_max_lead_s"]))
        # "~" and $VARS expand: a real arm's config keeps the state under ~/.ros
        self.estop_state_path = os.path.expandvars(os.path.expanduser(str(p["estop_state_path"])))
        try:
            estop_latched = read_latched_estop(self.estop_state_path) if self.estop_state_path else False
        except ValueError as error:
            raise ParameterError(f"parameter 'estop_state_path': {error}") from None
        self.supervisor = SafetySupervisor(
            float(p["watchdog_timeout_s"]), float(p["watchdog_hold_s"]), start_held_s=float(p["start_held_s"]),
            require_release=bool(p["require_estop_release"]), deadman_timeout_s=float(p["deadman_timeout_s"]),
            estop_latched=estop_latched)
        self.warnings = ThrottledWarnings(float(p["warn_interval_s"]), self.get_logger().warning)
        self.safe: SafeStream | None = None
        self.epoch_ns: int | None = None
        self._latest_horizon: tuple[np.ndarray, np.ndarray, float, float, bool] | None = None
        self._initial_state: dict[str, float] = {}
        self._have_state = False
        # closed loop: the latest measured state (stream time s, positions, velocities in joint-map order)
        self._measured: tuple[float, np.ndarray, np.ndarray] | None = None
        self._joint_index = {name: j for j, name in enumerate(self.joint_map.joint_names)}
        self._last_replan = -math.inf
        self.replans = 0  # closed-loop re-plans from the measured state
        self._created_mono = time.monotonic()
        self._pending_latency: tuple[float, float] | None = None  # (arrival monotonic, planning frontier)
        self.sent_messages = 0

        reliable = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.create_subscription(MotionHorizon, "horizon", self.on_horizon, reliable)
        # the e-stop works with any publisher: a best-effort volatile subscription matches every publisher,
        # a reliable transient-local one also receives the state a latched publisher sent before we started
        any_publisher = QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT,
                                   durability=DurabilityPolicy.VOLATILE)
        self.create_subscription(Bool, "estop", self.on_estop, latched)
        self.create_subscription(Bool, "estop", self.on_estop, any_publisher)
        if float(p["deadman_timeout_s"]) > 0:
            self.create_subscription(Bool, "deadman", self.on_deadman, any_publisher)
        self.create_subscription(JointState, "joint_states", self.on_joint_states, qos_profile_sensor_data)
        self.publisher = self.create_publisher(JointTrajectory, "joint_trajectory", reliable)
        self.action_client: ActionClient | None = None
        if p["output_mode"] == "action":
            self.action_client = ActionClient(self, FollowJointTrajectory, "follow_joint_trajectory")
        self.timing_publisher = (self.create_publisher(Float64MultiArray, "~/timing", 100)
                                 if p["publish_timing"] else None)
        # Under use_sim_time the stream is paced by the wall (steady) clock and plans by sim time: a timer on
        # a fast /clock would fire once per sim period (2000 callbacks per wall second at 20x), each sending
        # a chunk the next one mostly repeats. Each steady tick sends the points not sent yet up to
        # now + the look-ahead in sim time (lookahead_s x the clock's rate), so the work follows sim seconds
        # x points per sim second; at 1x it is one period's points per tick, as with the ROS-clock timer.
        self.sim_time = bool(self.get_parameter("use_sim_time").value)
        self.clock_rate = ClockRate()
        self._first_clock_ns: int | None = None
        self._first_clock_mono = math.inf
        if self.sim_time:
            # the rate from /clock itself: known before the stream's first look-ahead (ticks come too late)
            self.create_subscription(ClockMessage, "/clock", self.on_clock,
                                     QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT))
        self.create_timer(self.period_s, self.on_timer,
                          clock=Clock(clock_type=ClockType.STEADY_TIME) if self.sim_time else None)
        self.get_logger().info(
            f"library: {self.library.n_segments} segments ({time.perf_counter() - started:.1f} s to load; parameter "
            f"reading {self.library_reading or 'not recorded'}); joint map "
            f"{self.joint_map.name} ({len(self.joint_map.joint_names)} joints); "
            + (f"streaming {self.points_per_chunk} points every {self.period_s * 1e3:g} ms to " if not self.sim_time
               else f"use_sim_time: one point per {self.period_s * 1e3:g} ms of sim time, sent every "
                    f"{self.period_s * 1e3:g} ms of steady time up to lookahead_s x the /clock rate ahead, to ")
            + ("topic joint_trajectory" if self.action_client is None else "action follow_joint_trajectory"))

    def on_parameters_set(self, changed: dict[str, Any]) -> None:
        if "warn_interval_s" in changed:
            self.warnings.interval_s = float(self.params["warn_interval_s"])

    # ---- clock -------------------------------------------------------------------------------------
    def _now(self) -> float | None:
        """Seconds since the stream's epoch (None before the clock runs, e.g. no /clock yet)."""
        now_ns = self.get_clock().now().nanoseconds
        if now_ns == 0:
            return None
        if self.epoch_ns is None:
            self.epoch_ns = now_ns
        return (now_ns - self.epoch_ns) / NS_PER_S

    # ---- inputs ------------------------------------------------------------------------------------
    def on_horizon(self, message: MotionHorizon) -> None:
        now = self._now()
        if now is None or self.epoch_ns is None:
            return
        try:
            check_parameter_reading(message.parameter_reading, self.library_reading)
            means = np.array([[getattr(m, f) for f in PARAMETER_NAMES] for m in message.mean], dtype=float)
            stddevs = np.array([[getattr(s, f) for f in PARAMETER_NAMES] for s in message.stddev], dtype=float)
            stamp = message.first_step_stamp
            first = (stamp.sec * NS_PER_S + stamp.nanosec - self.epoch_ns) / NS_PER_S
            period = message.step_period.sec + message.step_period.nanosec * 1e-9
            means, stddevs = validate_horizon(means.reshape(-1, len(PARAMETER_NAMES)),
                                              stddevs.reshape(-1, len(PARAMETER_NAMES)), first, period, now,
                                              self._horizon_limits_now())
            self._latest_horizon = (means, stddevs, first, period, bool(message.in_silence))
            if self.safe is not None:
                self.safe.update_horizon(*self._latest_horizon)
        except (HorizonRejected, HorizonError) as error:
            key = error.field if isinstance(error, HorizonRejected) else "horizon"
            self.warnings.warn(key, f"dropped horizon: {error}", now)
            return
        self.supervisor.on_horizon(now)
        if self.safe is not None:
            self._pending_latency = (time.monotonic(), self.safe.planned_until)

    def on_estop(self, message: Bool) -> None:
        now = self._now()
        if now is None:
            now = 0.0  # before the clock runs (sim time): the state still counts from the start
        was_active, was_starting = self.supervisor.estop_active, self.supervisor.mode is SafetyMode.STARTING
        self.supervisor.on_estop(bool(message.data), now)
        changed = self.supervisor.estop_active != was_active or was_starting
        if self.estop_state_path and changed:
            try:
                write_latched_estop(self.estop_state_path, self.supervisor.estop_active)
            except OSError as error:  # the stop itself holds in memory; only its survival of a restart is lost
                self.get_logger().error(f"parameter 'estop_state_path': cannot write {self.estop_state_path}: {error}")
        if changed:
            self.get_logger().warning("e-stop " + ("ACTIVE: stopping" if message.data else "released"))
        if self.safe is not None:
            self._stream_once(self._now() or now)  # at once, not at the next tick

    def on_deadman(self, message: Bool) -> None:
        now = self._now()
        if now is not None:
            self.supervisor.on_heartbeat(bool(message.data), now)

    def on_clock(self, message: ClockMessage) -> None:
        if self._first_clock_ns is None:
            self._first_clock_ns = message.clock.sec * NS_PER_S + message.clock.nanosec
            self._first_clock_mono = time.monotonic()
        self.clock_rate.update(time.monotonic(), message.clock.sec + message.clock.nanosec * 1e-9)

    def on_joint_states(self, message: JointState) -> None:
        if self.safe is None:
            for name, position in zip(message.name, message.position, strict=False):
                if math.isfinite(position):
                    self._initial_state[name] = float(position)
            if all(n in self._initial_state for n in self.joint_map.joint_names):
                self._have_state = True  # the next timer tick starts the stream from here
            return
        measured = self._measured_state(message)
        if measured is not None:
            self._measured = measured

    def _measured_state(self, message: JointState) -> tuple[float, np.ndarray, np.ndarray] | None:
        """(stream time, positions, velocities) of the streamed joints; None if the message lacks one or
        holds a non-finite value (a bad message never drives a re-plan)."""
        n = len(self.joint_map.joint_names)
        q, v = np.full(n, np.nan), np.zeros(n)
        velocities = message.velocity if len(message.velocity) == len(message.name) else None
        for k, name in enumerate(message.name):
            j = self._joint_index.get(name)
            if j is not None and k < len(message.position):
                q[j] = message.position[k]
                if velocities is not None:
                    v[j] = velocities[k]
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(v))) or self.epoch_ns is None:
            return None
        stamp_ns = message.header.stamp.sec * NS_PER_S + message.header.stamp.nanosec
        now = self._now()
        t = (stamp_ns - self.epoch_ns) / NS_PER_S if stamp_ns else now
        if t is None or now is None or not now - 1.0 <= t <= now + 0.05:
            t = now  # unstamped, or stamped on another clock: take it as measured now
        return (t, q, v) if t is not None else None

    # ---- streaming ---------------------------------------------------------------------------------
    def _make_stream(self, start_time: float, positions: np.ndarray) -> AnimationStream:
        stream, self._prebuilt = self._prebuilt, None
        if stream is None:
            return AnimationStream(self.library, self.joint_map, self.limits, self.config, start_time, positions)
        stream.restart(start_time, positions)  # what a stream built here would be (AnimationStream.restart)
        return stream

    def _start_stream(self, now: float) -> None:
        rest = self.joint_map.rest_pose
        q0 = np.array([self._initial_state.get(n, rest[j]) for j, n in enumerate(self.joint_map.joint_names)])
        source = "joint_states" if self._initial_state else "the rest pose (no joint_states)"
        start = now
        if self.sim_time and self._first_clock_ns is not None and self.epoch_ns is not None:
            # from the clock's start (a replay's first /clock), not from the first tick after it, which a
            # fast clock has already left behind: the first chunk catches up (at most one look-ahead back)
            start = min(now, max((self._first_clock_ns - self.epoch_ns) / NS_PER_S, now - self.sim_lookahead_s()))
        self.safe = SafeStream(self._make_stream, self.limits, self.period_s, self.points_per_chunk, start, q0,
                               rest_speed_rad_s=float(self.params["rest_speed_rad_s"]))
        if self._latest_horizon is not None:
            self.safe.update_horizon(*self._latest_horizon)
        self.get_logger().info(f"stream starts from {source}")

    def on_timer(self) -> None:
        start = time.monotonic()
        now = self._now()
        if now is None:
            return
        if self.safe is None:
            if not (self._have_state or start - self._created_mono >= float(self.params["initial_state_timeout_s"])):
                return
            if self.sim_time and not (self.clock_rate.measured or start - self._first_clock_mono >= 0.5):
                return  # the first look-ahead needs the clock's rate (two /clock messages; a stopped clock: 0.5 s)
            self._start_stream(now)  # the first points follow at once, so the stream has no gap
        assert self.safe is not None
        latency = self._stream_once(now)
        if not self.sim_time:
            self.safe.prepare(now)
        if self.timing_publisher is not None:
            self.timing_publisher.publish(Float64MultiArray(data=[start, time.monotonic() - start, latency]))

    def _stream_once(self, now: float) -> float:
        """Send the chunk for ``now``; returns the horizon latency it completed (NaN if none)."""
        assert self.safe is not None and self.epoch_ns is not None
        self.safe.set_mode(self.supervisor.update(now), now)
        if self.safe.recover_if_stalled(now):
            self.warnings.warn("stall", "stream period missed by more than lookahead_s: the robot followed the "
                               "last message's braking tail; re-planning from there", now)
        else:
            self._follow_measured_state(now)
        rejected = self.safe.rejected_points
        if self.sim_time:
            chunk = self.safe.catch_up_chunk(now, self.sim_lookahead_s())
        else:
            chunk = self.safe.next_chunk(now)
        if self.safe.rejected_points > rejected:
            self.warnings.warn("limits", "points withheld (they would violate a limit): "
                               + "; ".join(self.safe.last_problems[:3]), now)
        if chunk is None:
            return math.nan
        message = trajectory_message(chunk, self.joint_map.joint_names, self.epoch_ns)
        if self.action_client is None:
            self.publisher.publish(message)
        elif self.action_client.server_is_ready():
            self.action_client.send_goal_async(FollowJointTrajectory.Goal(trajectory=message))
        else:
            self.warnings.warn("action", "action server follow_joint_trajectory is not available; not sending", now)
            return math.nan
        self.sent_messages += 1
        latency = math.nan
        if self._pending_latency is not None and chunk.planned_until > self._pending_latency[1] + 1e-9:
            latency = time.monotonic() - self._pending_latency[0]
            self._pending_latency = None
        return latency


    def _follow_measured_state(self, now: float) -> None:
        """Closed loop: when the measured arm is further than ``replan_tolerance_rad`` from what it was
        commanded (a late or rejected message, a lagging controller, a pause), re-plan from the measured
        position and velocity; at most once per ``replan_lag_s`` (the servo needs that long to answer)."""
        assert self.safe is not None
        tolerance, lag = float(self.params["replan_tolerance_rad"]), float(self.params["replan_lag_s"])
        if tolerance <= 0 or self._measured is None or now - self._last_replan < max(lag, self.period_s):
            return
        t, q, v = self._measured
        if not now - max(lag, 2 * self.period_s) <= t <= now + 1e-9:
            return  # no fresh measurement: the stall check covers a receiver that went quiet
        off, joint = self.safe.deviation(t, q, lag)
        if off <= tolerance:
            return
        restart = self.safe.grid_time(now)
        self.safe.restart_from(restart, q + v * (restart - t), v)
        self._last_replan = now
        self.replans += 1
        self.warnings.warn("replan", f"arm {off:.3f} rad off the commanded motion at "
                           f"{self.joint_map.joint_names[joint]!r}: re-planning from the measured state", now)

    def _horizon_limits_now(self) -> HorizonLimits:
        """The age/lead tolerances are wall-clock delays (queues, a busy executor): under a fast /clock
        they span that many more seconds of sim time."""
        if not self.sim_time:
            return self.horizon_limits
        rate = self.clock_rate.rate
        return HorizonLimits(self.horizon_limits.max_age_s * rate, self.horizon_limits.max_lead_s * rate)

    def sim_lookahead_s(self) -> float:
        """The look-ahead in sim time: ``lookahead_s`` of wall time at the clock's current rate (at most
        400 points: the stream's verified-point chain must still hold a sent point before ``now``)."""
        lookahead = float(self.params["lookahead_s"])
        return min(lookahead * self.clock_rate.rate, max(lookahead, 400 * self.period_s))

    def summary(self) -> str:
        safe = self.safe
        if safe is None:
            return f"motion_planner: sent {self.sent_messages} trajectories (the stream never started)"
        return (f"motion_planner: sent {self.sent_messages} trajectories; {safe.rejected_points} points withheld by "
                f"the limits check; {safe.stalls} stalls longer than the look-ahead; "
                f"{self.replans} re-plans from the measured state")


def _spin(node: MotionPlannerNode) -> None:
    # the ~60k objects made at start (library, scipy, ROS types) leave the collector's scans: a full
    # collection over them took 16-32 ms, a stream tick's worth of jitter several times over
    gc.freeze()
    rclpy.spin(node)


def main(args: list[str] | None = None) -> int:
    # bad parameters, joint maps, limits and library files exit 2 with one line naming them
    return run_node(MotionPlannerNode, args, name="motion_planner", description=__doc__ or "",
                    parameters=PARAMETERS, spin=_spin,
                    exit_codes={JointMapError: 2, LimitsError: 2, LibraryFormatError: 2, FileNotFoundError: 2},
                    on_exit=lambda node: say(node, node.summary()))


if __name__ == "__main__":
    sys.exit(main())
