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
(desired / actual / error of the goal's joints) at ``publish_rate_hz``; the result is SUCCESSFUL once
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

import math
import sys
import time
from pathlib import Path

import rclpy
from builtin_interfaces.msg import Time
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.action.server import ServerGoalHandle
from rclpy.clock import Clock as RosClock
from rclpy.clock import ClockType
from rclpy.executors import ExternalShutdownException
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.task import Future
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from gesture_interfaces.action import FollowJointTrajectory
from gesture_motion.character import default_limits_path, default_urdf_path
from gesture_sim.follower import TrajectoryCommand, TrajectoryError
from gesture_sim.renderer import Renderer, VideoWriter
from gesture_sim.simulation import Simulation

# wall time one headless_fast timer callback may run before the executor serves subscriptions again
HEADLESS_SLICE_S = 0.005
# name -> default; the same names, documented, are in config/simulator.yaml
PARAMETERS: dict[str, str | float | int | bool] = {
    "urdf_path": "",  # empty: the installed character, share/gesture_motion/urdf (gesture_motion.character)
    "limits_path": "",  # acceleration-limit YAML; empty: the character's, beside its URDF
    "control_rate_hz": 100.0,  # servo reference updates per second of sim time
    "publish_rate_hz": 100.0,  # joint_states per second of sim time (<= control_rate_hz)
    "headless_fast": False,  # step as fast as possible and publish /clock
    "realtime_factor": 1.0,  # sim seconds per node-clock second (ignored when headless_fast)
    "limit_policy": "clamp",  # trajectory positions outside the limits: "clamp" or "reject"
    "video_path": "",  # MP4 to write; empty: no video
    "audio_path": "",  # WAV (any ffmpeg input) muxed into the MP4; the MP4 ends where the audio ends
    "video_fps": 30.0,
    "width": 320,
    "height": 240,
    "duration_s": 0.0,  # stop after this much sim time; 0: run until shut down
    "snapshot_dir": "output/snapshots",  # where ~/snapshot writes PNGs (relative to the working directory)
}
# real-time mode never runs more than this much sim time per callback (after a stall it falls behind)
MAX_CATCH_UP_S = 0.1


def _seconds_to_time_msg(seconds: float) -> Time:
    sec, nanosec = divmod(round(seconds * 1e9), 1_000_000_000)
    return Time(sec=sec, nanosec=nanosec)


def _is_number(value: object) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)


def trajectory_command(message: JointTrajectory, start_time: float | None) -> TrajectoryCommand:
    """The ROS message as the follower's ROS-free command (no checks here: the follower validates)."""
    return TrajectoryCommand(
        joint_names=list(message.joint_names),
        times_from_start=[p.time_from_start.sec + p.time_from_start.nanosec * 1e-9 for p in message.points],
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
    """The goal the simulator is executing: its handle, end (sim time), joints and completion future."""

    def __init__(self, handle: ServerGoalHandle, end_time: float, joint_names: list[str], indices: list[int]) -> None:
        self.handle = handle
        self.end_time = end_time
        self.joint_names = joint_names
        self.indices = indices
        self.done: Future = Future()


class SimulatorNode(Node):
    """Thin wiring of parameters, topics, timers and the snapshot service around :class:`Simulation`."""

    def __init__(self) -> None:
        super().__init__("simulator")
        for name, default in PARAMETERS.items():
            # numbers accept ints or floats (":=50" and ":=50.0"); _check_parameters checks them
            dynamic = isinstance(default, float)
            self.declare_parameter(name, default, ParameterDescriptor(dynamic_typing=dynamic))
        p = {name: self.get_parameter(name).value for name in PARAMETERS}
        self._check_parameters(p)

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

    def _check_parameters(self, p: dict) -> None:
        """ValueError naming the first bad parameter."""
        positive = ("control_rate_hz", "publish_rate_hz", "realtime_factor", "video_fps", "width", "height")
        for name in positive:
            if not _is_number(p[name]) or not p[name] > 0:
                raise ValueError(f"parameter {name!r} must be a positive number, got {p[name]!r}")
        if p["publish_rate_hz"] > p["control_rate_hz"]:
            raise ValueError(
                f"parameter 'publish_rate_hz' ({p['publish_rate_hz']}) must not exceed "
                f"'control_rate_hz' ({p['control_rate_hz']})"
            )
        if not _is_number(p["duration_s"]) or p["duration_s"] < 0:
            raise ValueError(f"parameter 'duration_s' must be >= 0 (0 = forever), got {p['duration_s']!r}")
        if p["limit_policy"] not in ("clamp", "reject"):
            raise ValueError(f"parameter 'limit_policy' must be 'clamp' or 'reject', got {p['limit_policy']!r}")
        for name in ("urdf_path", "limits_path", "audio_path"):
            if p[name] and not Path(p[name]).is_file():
                raise ValueError(f"parameter {name!r}: file {p[name]!r} does not exist")
        if p["audio_path"] and not p["video_path"]:
            raise ValueError("parameter 'audio_path' is set but 'video_path' is empty (audio goes into the MP4)")
        if p["video_path"] and (int(p["width"]) % 2 or int(p["height"]) % 2):
            raise ValueError(f"parameters 'width'/'height' must be even for H.264, got {p['width']}x{p['height']}")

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
        stamp = message.header.stamp.sec + message.header.stamp.nanosec * 1e-9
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
        stamp = message.header.stamp.sec + message.header.stamp.nanosec * 1e-9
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
        active = _ActiveGoal(handle, begin + float(command.times_from_start[-1]), names,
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
        feedback.header.stamp = _seconds_to_time_msg(self._stamp_s(sim_time))
        feedback.joint_names = goal.joint_names
        feedback.desired = JointTrajectoryPoint(positions=desired_q[idx].tolist(), velocities=desired_v[idx].tolist())
        feedback.actual = JointTrajectoryPoint(positions=actual_q[idx].tolist(), velocities=actual_v[idx].tolist())
        feedback.error = JointTrajectoryPoint(positions=(desired_q[idx] - actual_q[idx]).tolist(),
                                              velocities=(desired_v[idx] - actual_v[idx]).tolist())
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
            self.get_logger().warning(f"setpoint limited: {self.sim.last_limited}", throttle_duration_sec=2.0)
        now = self.sim.time
        if self.clock_publisher is not None:
            self.clock_publisher.publish(Clock(clock=_seconds_to_time_msg(now)))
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
        message.header.stamp = _seconds_to_time_msg(self._stamp_s(sim_time))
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
            text = f"wrote {self._video.frames_written} frames to {self._video.path}"
            if self.context.ok():
                self.get_logger().info(text)
            else:  # after SIGINT the rosout publisher is gone
                print(f"[simulator] {text}", file=sys.stderr)
            self._video = None
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None


def main(args: list[str] | None = None) -> int:
    rclpy.init(args=args)
    node: SimulatorNode | None = None
    try:
        node = SimulatorNode()
        while rclpy.ok() and not node.finished:
            rclpy.spin_once(node, timeout_sec=0.05)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except _rclpy.RCLError:
        if rclpy.ok():
            raise
        # SIGINT/SIGTERM shut the context down in the middle of a callback (a publish failed): normal exit
    except (ValueError, FileNotFoundError) as error:  # bad parameters or character files
        print(f"simulator: {error}", file=sys.stderr)
        return 2
    finally:
        if node is not None:
            node.close()
            node.action_server.destroy()
            node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
