"""ROS 2 node ``simulator``: the MuJoCo character following ``joint_trajectory``, publishing ``joint_states``.

Topics: subscribes ``joint_trajectory`` (trajectory_msgs/JointTrajectory, reliable); publishes
``joint_states`` (sensor_msgs/JointState: position, velocity, effort) at ``publish_rate_hz`` of sim
time and, with ``headless_fast``, ``/clock`` (rosgraph_msgs/Clock). Service ``~/snapshot``
(std_srvs/Trigger) writes a PNG to ``snapshot_dir`` and returns its path in ``message``. Action
server ``follow_joint_trajectory`` (``trajectory_action``: goals, preemption, feedback, result codes).

Clocks (``sim_clock``): in real-time mode sim time runs at ``realtime_factor`` x the node clock;
``joint_states`` carry the node-clock stamp of their sim time, and a trajectory stamp starts it at the
matching sim time. Under ``use_sim_time`` the node waits for the first ``/clock``, then follows it (a
paused clock pauses the simulation). With ``headless_fast`` the simulation steps as fast as it can,
publishes its sim time on ``/clock`` and stamps everything in sim time. A zero stamp means "now".

Video (``video``): with ``video_path`` frame k shows sim time k / ``video_fps``; with ``audio_path`` the
MP4 ends with the shorter stream.

Safety (``simulation``): every control period the sampled trajectory passes a joint-limits stage (the
setpoint never moves faster than the URDF velocity and acceleration limits, whatever a publisher sends;
a warning, at most every 2 s, names the joint it held back). A trajectory that started in the past is
followed from now on; one that ended before now is rejected (both as joint_trajectory_controller does).
"""

from __future__ import annotations

import sys
import time
from pathlib import Path
from typing import Any

import rclpy
from rclpy.clock import Clock as RosClock
from rclpy.clock import ClockType
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger
from trajectory_msgs.msg import JointTrajectory

from gesture_motion.character import default_limits_path, default_urdf_path
from gesture_ros.main import run_node, say
from gesture_ros.parameters import ParameterNode
from gesture_ros.stamps import seconds_to_time
from gesture_ros.throttle import ThrottledWarnings
from gesture_sim.follower import TrajectoryError
from gesture_sim.node_parameters import PARAMETERS
from gesture_sim.renderer import Renderer
from gesture_sim.sim_clock import SimClock
from gesture_sim.simulation import Simulation
from gesture_sim.trajectory_action import TrajectoryActionServer, trajectory_command
from gesture_sim.video import VideoRecorder

# wall time one headless_fast timer callback may run before the executor serves subscriptions again
HEADLESS_SLICE_S = 0.005
# real-time mode never runs more than this much sim time per callback (after a stall it falls behind)
MAX_CATCH_UP_S = 0.1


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
        self.clock = SimClock(float(p["realtime_factor"]), self.headless_fast)
        self.on_parameters_set({})
        self.size = (int(p["width"]), int(p["height"]))
        self.finished = False
        self._next_publish_s = 0.0
        self.warnings = ThrottledWarnings(2.0, self.get_logger().warning)  # the limits stage, every control step
        self._snapshot_renderer: Renderer | None = None
        self._snapshots_taken = 0
        self.video = (VideoRecorder(self.sim.humanoid.model, *self.size, p["video_path"], float(p["video_fps"]),
                                    audio_path=p["audio_path"] or None) if p["video_path"] else None)

        reliable = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        self.create_subscription(JointTrajectory, "joint_trajectory", self.on_trajectory, reliable)
        self.joint_state_publisher = self.create_publisher(JointState, "joint_states", 10)
        self.clock_publisher = self.create_publisher(Clock, "/clock", 10) if self.headless_fast else None
        self.create_service(Trigger, "~/snapshot", self.on_snapshot)
        self.action = TrajectoryActionServer(self, self.sim, self.clock.stamp_s, self._sim_time_of)
        self._wall_start = time.monotonic()
        self._start_clock()
        # the timer runs on the steady clock and the step target is read from the node clock each time:
        # a sim-time timer would wait for a /clock that, headless, only this node publishes
        steady = RosClock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(0.001 if self.headless_fast else self.sim.control_period_s / self.clock.realtime_factor,
                          self.on_timer, clock=steady)
        mode = "headless, as fast as possible" if self.headless_fast else f"real time x{self.clock.realtime_factor:g}"
        self.get_logger().info(
            f"simulating {urdf_path.name} ({len(self.sim.joint_names)} joints, {mode}); "
            f"joint_states at {1.0 / self.publish_period_s:g} Hz" + (f"; video {self.video.path}" if self.video else "")
        )

    def on_parameters_set(self, changed: dict[str, Any]) -> None:
        self.publish_period_s = 1.0 / self.params["publish_rate_hz"]
        self.sim.follower.policy = self.params["limit_policy"]
        self.duration_s = float(self.params["duration_s"])
        self.snapshot_dir = Path(self.params["snapshot_dir"])

    def _start_clock(self) -> bool:
        """Whether sim time has started (real time: at the first non-zero node-clock reading)."""
        if self.clock.start(self.get_clock().now().nanoseconds * 1e-9) and self.get_parameter("use_sim_time").value:
            self.get_logger().info(f"first /clock {self.clock.origin_s:.3f} s: simulation starts")
        return self.headless_fast or self.clock.origin_s is not None

    def _sim_time_of(self, stamp_s: float) -> float:
        self._start_clock()
        return self.clock.sim_time_of(stamp_s)

    def on_trajectory(self, message: JointTrajectory) -> None:
        try:
            accepted = self.sim.submit(trajectory_command(message, self.action.start_time(message)))
        except TrajectoryError as error:
            self.get_logger().error(f"rejected trajectory: {error}")
            return
        if accepted.warnings:
            self.get_logger().warning("trajectory clamped: " + "; ".join(accepted.warnings))

    def on_timer(self) -> None:
        if self.finished or not self.context.ok():
            return
        if self.headless_fast:
            deadline = time.monotonic() + HEADLESS_SLICE_S
            while not self.finished and time.monotonic() < deadline:
                self._step()
            return
        if not self._start_clock():
            return  # use_sim_time and no /clock yet
        target = min(self.clock.target(self.get_clock().now().nanoseconds * 1e-9), self.sim.time + MAX_CATCH_UP_S)
        while not self.finished and self.sim.time + 0.5 * self.sim.control_period_s < target:
            self._step()

    def _step(self) -> None:
        if self.video is not None and self.video.due(self.sim.time):
            stopped = self.video.append(self.sim.humanoid.data, self.sim.time)
            if stopped:
                (self.get_logger().error if self.video.failed else self.get_logger().info)(stopped)
        limited = self.sim.limited_steps
        self.sim.step_control()
        if self.sim.limited_steps > limited:
            self.warnings.warn("limited", f"setpoint limited: {self.sim.last_limited}")
        now = self.sim.time
        if self.clock_publisher is not None:
            self.clock_publisher.publish(Clock(clock=seconds_to_time(now)))
        if now + 1e-9 >= self._next_publish_s:
            self._publish_joint_state(now)
            self.action.update(now)
            while self._next_publish_s <= now + 1e-9:
                self._next_publish_s += self.publish_period_s
        if self.duration_s > 0 and now + 1e-9 >= self.duration_s:
            self.finished = True
            wall = time.monotonic() - self._wall_start
            self.get_logger().info(f"duration {self.duration_s:g} s of sim time reached after {wall:.3f} s wall "
                                   f"({now / wall:.1f}x real time)")

    def _publish_joint_state(self, sim_time: float) -> None:
        positions, velocities, efforts = self.sim.joint_state()
        message = JointState()
        message.header.stamp = seconds_to_time(self.clock.stamp_s(sim_time))
        message.name = list(self.sim.joint_names)
        message.position = positions.tolist()
        message.velocity = velocities.tolist()
        message.effort = efforts.tolist()
        self.joint_state_publisher.publish(message)

    def on_snapshot(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        try:
            renderer = self.video.renderer if self.video is not None else self._snapshot_renderer
            if renderer is None:
                renderer = self._snapshot_renderer = Renderer(self.sim.humanoid.model, *self.size)
            self._snapshots_taken += 1
            path = self.snapshot_dir / f"snapshot_{self._snapshots_taken:04d}_t{self.sim.time:09.3f}.png"
            response.message = str(renderer.snapshot(self.sim.humanoid.data, path).resolve())
            response.success = True
        except (OSError, RuntimeError) as error:  # unwritable folder, no OpenGL context
            response.success = False
            response.message = f"snapshot failed: {error}"
            self.get_logger().error(response.message)
        return response

    def close(self) -> None:
        """Finalises the MP4 and frees the OpenGL contexts; called once on shutdown."""
        if self.video is not None:
            self.video.close()
            say(self, f"wrote {self.video.frames_written} frames to {self.video.path}")
            self.video = None
        if self._snapshot_renderer is not None:
            self._snapshot_renderer.close()
            self._snapshot_renderer = None


def _spin(node: SimulatorNode) -> None:
    while node.context.ok() and not node.finished:
        rclpy.spin_once(node, timeout_sec=0.05)


def _close(node: SimulatorNode) -> None:
    node.close()
    node.action.destroy()


def main(args: list[str] | None = None) -> int:
    # bad parameters and character files (URDF, limits) exit 2
    return run_node(SimulatorNode, args, name="simulator", description=__doc__ or "", parameters=PARAMETERS,
                    spin=_spin, exit_codes={ValueError: 2, FileNotFoundError: 2}, on_exit=_close)


if __name__ == "__main__":
    sys.exit(main())
