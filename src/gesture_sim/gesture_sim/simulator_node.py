"""ROS 2 node ``simulator``: the MuJoCo character following ``joint_trajectory``, publishing ``joint_states``.

Topics: subscribes ``joint_trajectory`` (trajectory_msgs/JointTrajectory, reliable); publishes
``joint_states`` (sensor_msgs/JointState: position, velocity, effort) at ``publish_rate_hz`` of sim
time and, with ``headless_fast``, ``/clock`` (rosgraph_msgs/Clock). Service ``~/snapshot``
(std_srvs/Trigger) writes a PNG to ``snapshot_dir`` and returns its path in ``message``.

Action server ``follow_joint_trajectory`` (gesture_interfaces/action/FollowJointTrajectory, the
field-compatible copy of control_msgs' action, which has no pip wheel): a goal's trajectory is checked
and merged exactly like a ``joint_trajectory`` message (replace-the-future from its stamp; zero = now).
A newer goal preempts the active one (that one ends *aborted* -- rclpy allows no other end for an
executing goal -- with error_code INVALID_GOAL and "preempted by a newer goal", the code
joint_trajectory_controller uses); a cancel request holds the current pose. Feedback
(desired / actual / error of the goal's joints, and ``index``: the goal point being approached, as
joint_trajectory_controller fills it; the multi-DOF fields stay empty) at ``publish_rate_hz``; the
result is SUCCESSFUL once
the trajectory's last point time has passed, else INVALID_JOINTS (unknown or repeated joint names),
OLD_HEADER_TIMESTAMP (ended before now) or INVALID_GOAL (any other check of the follower), with the
reason in ``error_string``. Path and goal tolerances are not evaluated.

Clocks: in real-time mode sim time runs at ``realtime_factor`` x the node clock (the ROS clock: system
time, or ``/clock`` with ``use_sim_time``) from its first valid reading t0 (sim time s <-> node-clock
stamp t0 + s / realtime_factor); ``joint_states`` carry the node-clock stamp of their sim time, and a
trajectory stamp (node clock) starts it at the matching sim time. Under ``use_sim_time`` the node
waits for the first ``/clock`` before it simulates (the clock reads 0 until then), then follows it:
an external clock at 2x runs the simulation at 2x, a paused clock pauses it; a stamped trajectory
that arrives before the first /clock starts at sim time 0. With
``headless_fast`` the simulation steps as fast as it can, publishes its sim time on ``/clock`` and
stamps everything, and reads trajectory stamps, in sim time. A zero stamp means "now" in both modes.

Video: with ``video_path`` frame k shows sim time k / ``video_fps``; with ``audio_path`` the MP4 ends
with the shorter stream, so when the audio ends first the video stops there (one log line) and the
simulation goes on; an ffmpeg failure likewise ends the video, not the node.

Safety: every control period the sampled trajectory passes a joint-limits stage (``simulation``: the
setpoint never moves faster than the URDF velocity and acceleration limits, whatever a publisher sends;
a warning, at most every 2 s, names the joint it held back). A trajectory that started in the past is
followed from now on; one that ended before now is rejected (both as joint_trajectory_controller does).

The algorithms live in ROS-free modules (``simulation``, ``follower``, ``model``, ``renderer``).
"""

from __future__ import annotations

import bisect
import sys
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import rclpy
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.action.server import ServerGoalHandle
from rclpy.clock import Clock as RosClock
from rclpy.clock import ClockType
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.task import Future
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from gesture_interfaces.action import FollowJointTrajectory
from gesture_motion.character import default_limits_path, default_urdf_path
from gesture_ros.main import run_node, say
from gesture_ros.parameters import Param, ParameterError, ParameterNode, ParameterTable
from gesture_ros.stamps import duration_to_seconds, seconds_to_time, time_to_seconds
from gesture_ros.throttle import ThrottledWarnings
from gesture_sim.follower import TrajectoryCommand, TrajectoryError
from gesture_sim.renderer import Renderer, VideoWriter
from gesture_sim.simulation import Simulation

# wall time one headless_fast timer callback may run before the executor serves subscriptions again
HEADLESS_SLICE_S = 0.005
# real-time mode never runs more than this much sim time per callback (after a stall it falls behind)
MAX_CATCH_UP_S = 0.1


def _check(p: Mapping[str, Any]) -> None:
    """What no single row can say: rates that agree, files that exist, an MP4 H.264 can write."""
    if p["publish_rate_hz"] > p["control_rate_hz"]:
        raise ParameterError(f"parameter 'publish_rate_hz': {p['publish_rate_hz']:g} Hz exceeds "
                             f"'control_rate_hz' ({p['control_rate_hz']:g} Hz)")
    for name in ("urdf_path", "limits_path", "audio_path"):
        if p[name] and not Path(p[name]).is_file():
            raise ParameterError(f"parameter '{name}': file {p[name]!r} does not exist")
    if p["audio_path"] and not p["video_path"]:
        raise ParameterError("parameter 'audio_path' is set but 'video_path' is empty (audio goes into the MP4)")
    if p["video_path"] and (p["width"] % 2 or p["height"] % 2):
        raise ParameterError(f"parameters 'width'/'height': expected even numbers for H.264, got "
                             f"{p['width']}x{p['height']}")


PARAMETERS = ParameterTable(
    Param("urdf_path", str, "", "the character's URDF; empty: the installed character (gesture_motion.character)"),
    Param("limits_path", str, "", "acceleration-limit YAML; empty: the character's, beside its URDF"),
    Param("control_rate_hz", float, 100.0, "servo reference updates per second of sim time", unit="Hz",
          range=(1.0, 10000.0)),
    Param("publish_rate_hz", float, 100.0, "joint_states per second of sim time (<= control_rate_hz)", unit="Hz",
          range=(0.1, 10000.0), read_only=False),
    Param("headless_fast", bool, False, "step as fast as possible, publish /clock and stamp in sim time"),
    Param("realtime_factor", float, 1.0, "sim seconds per node-clock second (real-time mode only)", unit="x",
          range=(0.01, 100.0)),
    Param("limit_policy", str, "clamp", "trajectory positions outside the limits", choices=("clamp", "reject"),
          read_only=False),
    Param("video_path", str, "", "MP4 to write (a frame per 1/video_fps of sim time); empty: no video"),
    Param("audio_path", str, "", "audio muxed into the MP4 (needs video_path); the MP4 ends with the shorter "
          "stream"),
    Param("video_fps", float, 30.0, "video frames per second of sim time", unit="Hz", range=(1.0, 240.0)),
    Param("width", int, 320, "render width (even for H.264)", unit="px", range=(16, 4096)),
    Param("height", int, 240, "render height (even for H.264)", unit="px", range=(16, 4096)),
    Param("duration_s", float, 0.0, "stop after this much sim time and finalise the MP4; 0: run until shut down",
          unit="s", range=(0.0, 1e7), read_only=False),
    Param("snapshot_dir", str, "output/snapshots", "where ~/snapshot writes PNGs (relative to the working "
          "directory)", read_only=False),
    checks=[_check],
)


def trajectory_command(message: JointTrajectory, start_time: float | None) -> TrajectoryCommand:
    """The ROS message as the follower's ROS-free command (no checks here: the follower validates)."""
    return TrajectoryCommand(
        joint_names=list(message.joint_names),
        times_from_start=[duration_to_seconds(p.time_from_start) for p in message.points],
        positions=[list(p.positions) for p in message.points],
        velocities=[list(p.velocities) for p in message.points],
        accelerations=[list(p.accelerations) for p in message.points],
        start_time=start_time,
    )


def goal_error_code(joint_names: list[str], known: tuple[str, ...], end_time: float, now: float) -> int:
    """The FollowJointTrajectory result code of a goal the follower rejected (or SUCCESSFUL if none applies)."""
    result = FollowJointTrajectory.Result
    if len(set(joint_names)) != len(joint_names) or any(n not in known for n in joint_names) or not joint_names:
        return result.INVALID_JOINTS
    if end_time < now:
        return result.OLD_HEADER_TIMESTAMP
    return result.INVALID_GOAL


class _ActiveGoal:
    """The goal the simulator is executing: its handle, point times (sim time), joints and completion future."""

    def __init__(self, handle: ServerGoalHandle, point_times: list[float], joint_names: list[str],
                 indices: list[int]) -> None:
        self.handle = handle
        self.point_times = point_times
        self.end_time = point_times[-1]
        self.joint_names = joint_names
        self.indices = indices
        self.done: Future = Future()


class SimulatorNode(ParameterNode):
    """Thin wiring of parameters, topics, timers and the snapshot service around :class:`Simulation`."""

    def __init__(self, **node_kwargs: Any) -> None:
        super().__init__("simulator", PARAMETERS, **node_kwargs)
        p = self.params
        urdf_path = Path(p["urdf_path"]) if p["urdf_path"] else default_urdf_path()
        limits_path = Path(p["limits_path"]) if p["limits_path"] else None
        if limits_path is None and urdf_path.resolve() == default_urdf_path().resolve():
            limits_path = default_limits_path()
        self.sim = Simulation(
            urdf_path, limits_path, control_rate_hz=float(p["control_rate_hz"]), policy=p["limit_policy"]
        )
        self.headless_fast = bool(p["headless_fast"])
        self.realtime_factor = float(p["realtime_factor"])
        self.publish_period_s = 1.0 / float(p["publish_rate_hz"])
        self.duration_s = float(p["duration_s"])
        self.snapshot_dir = Path(p["snapshot_dir"])
        self.size = (int(p["width"]), int(p["height"]))
        self.finished = False
        self._next_publish_s = 0.0
        self.warnings = ThrottledWarnings(2.0, self.get_logger().warning)  # the limits stage, every control step

        self._renderer: Renderer | None = None
        self._snapshots_taken = 0
        self._video: VideoWriter | None = None
        self._video_stopped = False  # ffmpeg ended the file (audio track over) or failed: no more frames
        self.frame_period_s = 1.0 / float(p["video_fps"])
        if p["video_path"]:
            self._renderer = Renderer(self.sim.humanoid.model, *self.size)
            self._video = VideoWriter(
                p["video_path"], float(p["video_fps"]), *self.size, audio_path=p["audio_path"] or None
            )

        reliable = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        self.create_subscription(JointTrajectory, "joint_trajectory", self.on_trajectory, reliable)
        self.joint_state_publisher = self.create_publisher(JointState, "joint_states", 10)
        self.clock_publisher = self.create_publisher(Clock, "/clock", 10) if self.headless_fast else None
        self.create_service(Trigger, "~/snapshot", self.on_snapshot)
        self._active_goal: _ActiveGoal | None = None
        self.action_server = ActionServer(
            self, FollowJointTrajectory, "follow_joint_trajectory", self.execute_goal,
            goal_callback=lambda _request: GoalResponse.ACCEPT,
            cancel_callback=lambda _handle: CancelResponse.ACCEPT, result_timeout=1)
        self._wall_start = time.monotonic()
        # t0, the node-clock time of sim time 0: set at the first valid clock reading (under use_sim_time
        # the node clock is 0 until the first /clock arrives, and t0 = 0 would put every stamp in 1970)
        self._ros_start_s: float | None = None
        self._origin_once()
        # the timer runs on the steady clock and the step target is read from the node clock each time:
        # a sim-time timer would wait for a /clock that, headless, only this node publishes
        steady = RosClock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(0.001 if self.headless_fast else self.sim.control_period_s / self.realtime_factor,
                          self.on_timer, clock=steady)
        mode = "headless, as fast as possible" if self.headless_fast else f"real time x{self.realtime_factor:g}"
        self.get_logger().info(
            f"simulating {urdf_path.name} ({len(self.sim.joint_names)} joints, {mode}); "
            f"joint_states at {1.0 / self.publish_period_s:g} Hz"
            + (f"; video {p['video_path']}" if self._video else "")
        )

    def on_parameters_set(self, changed: dict[str, Any]) -> None:
        self.publish_period_s = 1.0 / self.params["publish_rate_hz"]
        self.sim.follower.policy = self.params["limit_policy"]
        self.duration_s = self.params["duration_s"]
        self.snapshot_dir = Path(self.params["snapshot_dir"])

    def _ros_now_s(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _origin_once(self) -> float | None:
        """t0 (node-clock s of sim time 0), fixed at the first non-zero node-clock reading; None before."""
        if self._ros_start_s is None and not self.headless_fast:
            now = self._ros_now_s()
            if now > 0.0:
                self._ros_start_s = now
                if self.get_parameter("use_sim_time").value:
                    self.get_logger().info(f"first /clock {now:.3f} s: simulation starts")
        return self._ros_start_s

    def on_trajectory(self, message: JointTrajectory) -> None:
        stamp = time_to_seconds(message.header.stamp)
        start: float | None = None
        if stamp != 0.0:
            start = self._sim_time_of_stamp(stamp)
        try:
            accepted = self.sim.submit(trajectory_command(message, start))
        except TrajectoryError as error:
            self.get_logger().error(f"rejected trajectory: {error}")
            return
        if accepted.warnings:
            self.get_logger().warning("trajectory clamped: " + "; ".join(accepted.warnings))

    async def execute_goal(self, handle: ServerGoalHandle) -> FollowJointTrajectory.Result:
        """Merge the goal's trajectory like a topic message; wait (without blocking the loop) until it ends."""
        message: JointTrajectory = handle.request.trajectory
        stamp = time_to_seconds(message.header.stamp)
        start = self._sim_time_of_stamp(stamp) if stamp != 0.0 else None
        command = trajectory_command(message, start)
        result = FollowJointTrajectory.Result()
        try:
            self.sim.submit(command)
        except TrajectoryError as error:
            last = command.times_from_start[-1] if command.times_from_start else 0.0
            end = (self.sim.time if start is None else start) + last
            result.error_code = goal_error_code(list(command.joint_names), self.sim.joint_names, end, self.sim.time)
            result.error_string = str(error)
            handle.abort()
            return result
        names = list(message.joint_names)
        begin = self.sim.time if start is None else start
        active = _ActiveGoal(handle, [begin + float(t) for t in command.times_from_start], names,
                             [self.sim.joint_names.index(n) for n in names])
        if self._active_goal is not None:
            self._active_goal.done.set_result("preempted")
        self._active_goal = active
        outcome = await active.done
        if self._active_goal is active:
            self._active_goal = None
        if outcome == "succeeded":
            handle.succeed()
            result.error_code = FollowJointTrajectory.Result.SUCCESSFUL
        elif outcome == "preempted":
            if handle.is_cancel_requested:
                handle.canceled()
            else:
                handle.abort()  # an executing goal can only be aborted (rclpy's goal state machine)
            result.error_code = FollowJointTrajectory.Result.INVALID_GOAL
            result.error_string = "preempted by a newer goal"
        else:
            handle.canceled()
            result.error_code = FollowJointTrajectory.Result.SUCCESSFUL
            result.error_string = "canceled: holding the current pose"
        return result

    def _update_goal(self, sim_time: float) -> None:
        """Feedback, end and cancel of the active goal (called at the joint_states rate)."""
        goal = self._active_goal
        if goal is None or goal.done.done():
            return
        if goal.handle.is_cancel_requested:
            self.sim.follower.hold(self.sim.joint_state()[0], sim_time)
            goal.done.set_result("canceled")
            return
        desired_q, desired_v = self.sim.follower.sample(sim_time)
        actual_q, actual_v, _ = self.sim.joint_state()
        idx = goal.indices
        feedback = FollowJointTrajectory.Feedback()
        feedback.header.stamp = seconds_to_time(self._stamp_s(sim_time))
        feedback.joint_names = goal.joint_names
        feedback.desired = JointTrajectoryPoint(positions=desired_q[idx].tolist(), velocities=desired_v[idx].tolist())
        feedback.actual = JointTrajectoryPoint(positions=actual_q[idx].tolist(), velocities=actual_v[idx].tolist())
        feedback.error = JointTrajectoryPoint(positions=(desired_q[idx] - actual_q[idx]).tolist(),
                                              velocities=(desired_v[idx] - actual_v[idx]).tolist())
        # JTC's "next point": before the first point 0, inside segment [t_i, t_i+1) i + 1, after the last len
        feedback.index = bisect.bisect_right(goal.point_times, sim_time + 1e-9)
        goal.handle.publish_feedback(feedback)
        if sim_time + 1e-9 >= goal.end_time:
            goal.done.set_result("succeeded")

    def on_timer(self) -> None:
        if self.finished or not self.context.ok():
            return
        if self.headless_fast:
            deadline = time.monotonic() + HEADLESS_SLICE_S
            while not self.finished and time.monotonic() < deadline:
                self._step()
            return
        origin = self._origin_once()
        if origin is None:
            return  # use_sim_time and no /clock yet
        target = (self._ros_now_s() - origin) * self.realtime_factor
        target = min(target, self.sim.time + MAX_CATCH_UP_S)
        while not self.finished and self.sim.time + 0.5 * self.sim.control_period_s < target:
            self._step()

    def _step(self) -> None:
        # video frame k shows the state at sim time k / video_fps, so a run of duration_s has
        # duration_s * video_fps frames
        if self._video is not None and self._renderer is not None and not self._video_stopped:
            if self.sim.time + 1e-9 >= self._video.frames_written * self.frame_period_s:
                self._append_frame()
        limited = self.sim.limited_steps
        self.sim.step_control()
        if self.sim.limited_steps > limited:
            self.warnings.warn("limited", f"setpoint limited: {self.sim.last_limited}")
        now = self.sim.time
        if self.clock_publisher is not None:
            self.clock_publisher.publish(Clock(clock=seconds_to_time(now)))
        if now + 1e-9 >= self._next_publish_s:
            self._publish_joint_state(now)
            self._update_goal(now)
            while self._next_publish_s <= now + 1e-9:
                self._next_publish_s += self.publish_period_s
        if self.duration_s > 0 and now + 1e-9 >= self.duration_s:
            self.finished = True
            wall = time.monotonic() - self._wall_start
            self.get_logger().info(
                f"duration {self.duration_s:g} s of sim time reached after {wall:.3f} s wall "
                f"({now / wall:.1f}x real time)"
            )

    def _append_frame(self) -> None:
        """One video frame; when ffmpeg has stopped (audio ended, or failed) video stops, the simulation goes on."""
        assert self._video is not None and self._renderer is not None
        try:
            taken = self._video.append(self._renderer.render(self.sim.humanoid.data))
        except OSError as error:  # ffmpeg died (disk full, killed): lose the video, not the node
            self.get_logger().error(f"video {self._video.path} stopped at sim time {self.sim.time:.3f} s: "
                                    f"{str(error).splitlines()[0]}")
            self._video_stopped = True
            return
        if not taken:
            self._video_stopped = True
            self.get_logger().info(
                f"audio track ended: video {self._video.path} ends at sim time {self.sim.time:.3f} s "
                f"({self._video.frames_written} frames); simulation continues")

    def _stamp_s(self, sim_time: float) -> float:
        if self.headless_fast:
            return sim_time
        origin = self._origin_once()
        return (0.0 if origin is None else origin) + sim_time / self.realtime_factor

    def _sim_time_of_stamp(self, stamp_s: float) -> float:
        """Inverse of ``_stamp_s``: the sim time a node-clock (or, headless, sim-clock) stamp refers to."""
        if self.headless_fast:
            return stamp_s
        origin = self._origin_once()
        if origin is None:  # no clock yet: the simulation has not started, so the trajectory starts with it
            return 0.0
        return (stamp_s - origin) * self.realtime_factor

    def _publish_joint_state(self, sim_time: float) -> None:
        positions, velocities, efforts = self.sim.joint_state()
        message = JointState()
        message.header.stamp = seconds_to_time(self._stamp_s(sim_time))
        message.name = list(self.sim.joint_names)
        message.position = positions.tolist()
        message.velocity = velocities.tolist()
        message.effort = efforts.tolist()
        self.joint_state_publisher.publish(message)

    def on_snapshot(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        try:
            if self._renderer is None:
                self._renderer = Renderer(self.sim.humanoid.model, *self.size)
            self._snapshots_taken += 1
            path = self.snapshot_dir / f"snapshot_{self._snapshots_taken:04d}_t{self.sim.time:09.3f}.png"
            response.message = str(self._renderer.snapshot(self.sim.humanoid.data, path).resolve())
            response.success = True
        except (OSError, RuntimeError) as error:  # unwritable folder, no OpenGL context
            response.success = False
            response.message = f"snapshot failed: {error}"
            self.get_logger().error(response.message)
        return response

    def close(self) -> None:
        """Finalises the MP4 and frees the OpenGL context; called once on shutdown."""
        if self._video is not None:
            self._video.close()
            say(self, f"wrote {self._video.frames_written} frames to {self._video.path}")
            self._video = None
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None


def _spin(node: SimulatorNode) -> None:
    while node.context.ok() and not node.finished:
        rclpy.spin_once(node, timeout_sec=0.05)


def _close(node: SimulatorNode) -> None:
    node.close()
    node.action_server.destroy()


def main(args: list[str] | None = None) -> int:
    # bad parameters and character files (URDF, limits) exit 2
    return run_node(SimulatorNode, args, name="simulator", description=__doc__ or "", parameters=PARAMETERS,
                    spin=_spin, exit_codes={ValueError: 2, FileNotFoundError: 2}, on_exit=_close)


if __name__ == "__main__":
    sys.exit(main())
