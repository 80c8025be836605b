"""ROS 2 node ``motion_planner``: predicted motion-parameter horizons in, a safe joint-trajectory stream out.

Levine (2009), chapter 7: segments of a motion library are selected against the latest horizon
(section 7.2) and blended (section 7.4) by :class:`motion_planner.planner.AnimationStream`; this node
wires it to ROS and adds the robot-side safety (the README's safety model): the e-stop, deadman and
watchdog (:mod:`motion_planner.watchdog`), the limits check on every point and the braking tail of every
message (:mod:`motion_planner.trajectory_stream`), the closed loop (:mod:`motion_planner.closed_loop`).
Parameters: ``node_parameters`` (``--help`` prints the table; ``config/motion_planner.yaml`` gives the
reasons); a bad value stops the node at start with a line naming it (exit status 2), and ``ros2 param
set`` refuses it with the reason.

Topics (relative names; ``config/graph.yaml`` remaps them):

- in ``horizon`` (gesture_interfaces/MotionHorizon, reliable): the latest one is kept; bad ones (empty,
  NaN, sizes, stamps too old or too far ahead) are dropped with a warning naming the field.
- in ``emphasis`` (std_msgs/Header, reliable): the prosody node's onset of a loud syllable; the stream cuts the
  playing segment at the message's arrival, plans a stroke ``stroke_rise_s`` after it (the look-ahead already
  sent planned again) and sends the replacing chunk at once.
- in ``estop`` (std_msgs/Bool, any publisher QoS): ``true`` stops at once within the acceleration limits
  and holds; ``false`` releases, and motion resumes with the next horizon. A starting planner holds until
  it has heard the state (``start_held_s``, ``require_estop_release``); ``estop_state_path`` keeps a
  latched stop across restarts. In ``deadman`` (std_msgs/Bool) when ``deadman_timeout_s`` > 0.
- in ``joint_states`` (sensor_msgs/JointState, best effort): the start pose, then the closed loop.
- out ``joint_trajectory`` (trajectory_msgs/JointTrajectory, reliable) in ``output_mode`` ``topic``,
  or goals of the action ``follow_joint_trajectory`` in ``action`` mode (gesture_interfaces' copy of
  control_msgs' action, field for field): every stream period the points from now to ``lookahead_s``
  ahead and a braking tail (``header.stamp`` = the first point's ROS time). Receivers *replace the
  future* from the stamp on, as joint_trajectory_controller does. Pacing in real time, under a replay's
  ``/clock`` and in lockstep: :mod:`motion_planner.stream_clock`.
- out ``~/timing`` (std_msgs/Float64MultiArray) when ``publish_timing``: per period [callback start
  (CLOCK_MONOTONIC s), duration (s), horizon latency (s, NaN if none)] for ``bench/bench_planner_node.py``.
"""

from __future__ import annotations

import gc
import math
import sys
import time
from typing import Any

import rclpy
from rclpy.action import ActionClient
from rclpy.clock import Clock, ClockType
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from rosgraph_msgs.msg import Clock as ClockMessage
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool, Float64MultiArray, Header
from trajectory_msgs.msg import JointTrajectory

from gesture_interfaces.action import FollowJointTrajectory
from gesture_interfaces.msg import MotionHorizon
from gesture_ros.cdr import CdrError
from gesture_ros.main import run_node, say
from gesture_ros.parameters import ParameterNode
from gesture_ros.stamps import NS_PER_S
from gesture_ros.throttle import ThrottledWarnings
from motion_planner.joint_map import load_joint_map
from motion_planner.node_parameters import PARAMETERS, STARTUP_ERRORS, estop_state_path, load_library, stream_session
from motion_planner.ros_messages import horizon_from_cdr, joint_state_arrays, trajectory_cdr, trajectory_message
from motion_planner.selection import HorizonError
from motion_planner.trajectory_stream import HorizonRejected, check_parameter_reading
from motion_planner.watchdog import persist_estop


class MotionPlannerNode(ParameterNode):
    """Thin wiring of parameters, topics, the action client and the stream timer around a
    :class:`~motion_planner.stream_session.StreamSession` (see the module docstring)."""

    def __init__(self, **node_kwargs: Any) -> None:
        super().__init__("motion_planner", PARAMETERS, **node_kwargs)
        p = self.params
        started = time.perf_counter()
        self.library = load_library(p)
        self.library_reading = str(self.library.metadata.get("reading", ""))
        self.joint_map = load_joint_map(p["joint_map"])
        self.joint_map.check_library_joints(self.library.joint_names)
        self.period_s = 1.0 / float(p["stream_rate_hz"])
        self.estop_state_path = estop_state_path(p)
        self.lockstep = bool(p["lockstep"])  # horizons wait for the next tick: output depends on ROS time alone
        self.warnings = ThrottledWarnings(float(p["warn_interval_s"]), self.get_logger().warning)
        self.session = stream_session(p, self.library, self.joint_map, bool(self.get_parameter("use_sim_time").value),
                                      self.warnings.warn)
        clock = self.session.clock
        self.epoch_ns: int | None = None
        self._created_mono = time.monotonic()
        self._pending_latency: tuple[float, float] | None = None  # (arrival monotonic, planning frontier)
        self.sent_messages = 0
        self.horizons_received = 0
        # lockstep: horizons and emphasis onsets (their arrival times) in the order they came, applied at the tick
        self._queued: list[bytes | float] = []

        reliable = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
        # raw: read field by field (ros_messages.horizon_from_cdr), not as a message object per step
        self.create_subscription(MotionHorizon, "horizon", self.on_horizon, reliable, raw=True)
        self.create_subscription(Header, "emphasis", self.on_emphasis, reliable)
        self.emphasis_received = 0
        # the e-stop works with any publisher: a best-effort volatile subscription matches every publisher,
        # a reliable transient-local one also receives the state a latched publisher sent before we started
        any_publisher = QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT,
                                   durability=DurabilityPolicy.VOLATILE)
        self.estop_topic = self.create_subscription(Bool, "estop", self.on_estop, latched).topic_name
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
        if clock.mode == "sim":
            # the rate from /clock itself: known before the stream's first look-ahead (ticks come too late)
            self.create_subscription(ClockMessage, "/clock", self.on_clock,
                                     QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT))
        self.create_timer(clock.timer_period_s, self.on_timer,
                          clock=Clock(clock_type=ClockType.STEADY_TIME) if clock.steady_timer else None)
        self.get_logger().info(
            f"library: {self.library.n_segments} segments ({time.perf_counter() - started:.1f} s to load; parameter "
            f"reading {self.library_reading or 'not recorded'}); joint map {self.joint_map.name} "
            f"({len(self.joint_map.joint_names)} joints); {clock.describe(self.session.points_per_chunk)} to "
            + ("topic joint_trajectory" if self.action_client is None else "action follow_joint_trajectory"))

    def on_parameters_set(self, changed: dict[str, Any]) -> None:
        if "warn_interval_s" in changed:
            self.warnings.interval_s = float(self.params["warn_interval_s"])

    def _now(self) -> float | None:
        """Seconds since the stream's epoch (None before the clock runs, e.g. no /clock yet)."""
        now_ns = self.get_clock().now().nanoseconds
        if now_ns == 0:
            return None
        if self.epoch_ns is None:
            self.epoch_ns = now_ns
        return (now_ns - self.epoch_ns) / NS_PER_S

    # ---- inputs ------------------------------------------------------------------------------------
    def on_horizon(self, data: bytes) -> None:
        self.horizons_received += 1
        if self.lockstep:
            self._queued.append(bytes(data))
            return
        self._apply_horizon(data)

    def _apply_horizon(self, data: bytes) -> None:
        now = self._now()
        if now is None or self.epoch_ns is None:
            return
        try:
            horizon = horizon_from_cdr(data, self.epoch_ns)
            check_parameter_reading(horizon.parameter_reading, self.library_reading)
            self.session.on_horizon(horizon.means, horizon.stddevs, horizon.first_step_time, horizon.step_period_s,
                                    now, horizon.in_silence)
        except (HorizonRejected, HorizonError, CdrError) as error:
            key = (error.key if isinstance(error, HorizonRejected)
                   else "horizon_bytes" if isinstance(error, CdrError) else "horizon")
            self.warnings.warn(key, f"dropped horizon: {error}", now)
            return
        if self.session.safe is not None:
            self._pending_latency = (time.monotonic(), self.session.safe.planned_until)

    def on_emphasis(self, message: Header) -> None:
        """A loud syllable begins (its arrival is the onset: the stream re-plans from it and sends at once)."""
        self.emphasis_received += 1
        now = self._now() if self.epoch_ns is not None else None  # before the first tick no stream runs
        if now is None:
            return
        if self.lockstep:  # re-planned from its arrival at the next tick, in order with the horizons
            self._queued.append(now)
            return
        if self.session.on_emphasis_onset(now):
            self._stream_once(now)

    def on_estop(self, message: Bool) -> None:
        now = self._now()
        now = 0.0 if now is None else now  # before the clock runs (sim time): the state counts from the start
        if self.session.supervisor.on_estop(bool(message.data), now):
            if self.estop_state_path and (problem := persist_estop(self.estop_state_path, bool(message.data))):
                self.get_logger().error(f"parameter 'estop_state_path': {problem}")
            self.get_logger().warning("e-stop " + ("ACTIVE: stopping" if message.data else "released"))
        if self.session.safe is not None:
            self._stream_once(self._now() or now)  # at once, not at the next tick

    def on_deadman(self, message: Bool) -> None:
        now = self._now()
        if now is not None:
            self.session.supervisor.on_heartbeat(bool(message.data), now)

    def on_clock(self, message: ClockMessage) -> None:
        self.session.clock.on_clock(time.monotonic(), message.clock.sec * NS_PER_S + message.clock.nanosec)

    def on_joint_states(self, message: JointState) -> None:
        if self.session.safe is None:
            self.session.observe_start_pose(message.name, message.position)
            return
        now = self._now()
        if now is not None and self.epoch_ns is not None:
            measured = joint_state_arrays(message, self.session.joint_index, self.epoch_ns, now)
            if measured is not None:
                self.session.closed_loop.measure(*measured)

    # ---- streaming ---------------------------------------------------------------------------------
    def on_timer(self) -> None:
        start = time.monotonic()
        now = self._now()
        if now is None or self.epoch_ns is None:
            return
        if self.session.supervisor.starting:  # a latched e-stop state may still be on its way from a known publisher
            self.session.supervisor.on_estop_publisher(self.count_publishers(self.estop_topic) > 0, now)
        queued, self._queued = self._queued, []
        for item in queued:
            if isinstance(item, float):
                self.session.on_emphasis_onset(item)
            else:
                self._apply_horizon(item)
        if self.session.safe is None:
            waited = now if self.lockstep else start - self._created_mono  # lockstep: ROS time since the epoch
            if not (self.session.has_start_pose or waited >= float(self.params["initial_state_timeout_s"])):
                return
            if not self.session.clock.ready(start):
                return
            source = self.session.start(now, self.epoch_ns)  # the first points follow at once: no gap
            self.get_logger().info(f"stream starts from {source}")
        latency = self._stream_once(now)
        self.session.after_send(now)
        if self.timing_publisher is not None:
            self.timing_publisher.publish(Float64MultiArray(data=[start, time.monotonic() - start, latency]))

    def _stream_once(self, now: float) -> float:
        """Send the chunk for ``now``; returns the horizon latency it completed (NaN if none)."""
        assert self.epoch_ns is not None
        chunk = self.session.tick(now)
        if chunk is None:
            return math.nan
        if self.action_client is None:  # serialised directly: no message object per point
            self.publisher.publish(trajectory_cdr(chunk, self.joint_map.joint_names, self.epoch_ns))
        elif self.action_client.server_is_ready():
            message = trajectory_message(chunk, self.joint_map.joint_names, self.epoch_ns)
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

    def summary(self) -> str:
        return f"motion_planner: sent {self.sent_messages} trajectories; " + self.session.summary()


def _spin(node: MotionPlannerNode) -> None:
    # the ~60k objects made at start (library, scipy, ROS types) leave the collector's scans: a full
    # collection over them took 16-32 ms, a stream tick's worth of jitter several times over
    gc.freeze()
    rclpy.spin(node)


def main(args: list[str] | None = None) -> int:
    # bad parameters, joint maps, limits, library and model files exit 2 with one line naming them
    return run_node(MotionPlannerNode, args, name="motion_planner", description=__doc__ or "",
                    parameters=PARAMETERS, spin=_spin, exit_codes=dict.fromkeys(STARTUP_ERRORS, 2),
                    on_exit=lambda node: say(node, node.summary()))


if __name__ == "__main__":
    sys.exit(main())
