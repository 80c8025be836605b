"""The simulator's trajectory inputs as ROS: ``JointTrajectory`` messages and the FollowJointTrajectory
action (gesture_interfaces' field-compatible copy of control_msgs' action, which has no pip wheel).

A goal's trajectory is checked and merged exactly like a ``joint_trajectory`` message
(replace-the-future from its stamp; zero = now). A newer goal preempts the active one (that one ends
*aborted* -- rclpy allows no other end for an executing goal -- with error_code INVALID_GOAL and
"preempted by a newer goal", the code joint_trajectory_controller uses); a cancel request holds the
current pose. Feedback (desired / actual / error of the goal's joints, and ``index``: the goal point
being approached, as joint_trajectory_controller fills it; the multi-DOF fields stay empty) at the
joint_states rate; the result is SUCCESSFUL once the trajectory's last point time has passed, else
INVALID_JOINTS (unknown or repeated joint names), OLD_HEADER_TIMESTAMP (ended before now) or
INVALID_GOAL (any other check of the follower), with the reason in ``error_string``. Path and goal
tolerances are not evaluated.
"""

from __future__ import annotations

import bisect
from collections.abc import Callable

from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.action.server import ServerGoalHandle
from rclpy.node import Node
from rclpy.task import Future
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from gesture_interfaces.action import FollowJointTrajectory
from gesture_ros.stamps import duration_to_seconds, seconds_to_time, time_to_seconds
from gesture_sim.follower import TrajectoryCommand, TrajectoryError
from gesture_sim.simulation import Simulation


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


class TrajectoryActionServer:
    """``follow_joint_trajectory`` on ``node`` for ``sim``; ``stamp_s`` and ``sim_time_of`` convert between
    sim time and the node's stamps (:class:`gesture_sim.sim_clock.SimClock`)."""

    def __init__(self, node: Node, sim: Simulation, stamp_s: Callable[[float], float],
                 sim_time_of: Callable[[float], float]) -> None:
        self.sim = sim
        self._stamp_s = stamp_s
        self._sim_time_of = sim_time_of
        self._active: _ActiveGoal | None = None
        self.server = ActionServer(
            node, FollowJointTrajectory, "follow_joint_trajectory", self.execute,
            goal_callback=lambda _request: GoalResponse.ACCEPT,
            cancel_callback=lambda _handle: CancelResponse.ACCEPT, result_timeout=1)

    def start_time(self, message: JointTrajectory) -> float | None:
        """Sim time a message's stamp starts it at (None: zero stamp, now)."""
        stamp = time_to_seconds(message.header.stamp)
        return self._sim_time_of(stamp) if stamp != 0.0 else None

    async def execute(self, handle: ServerGoalHandle) -> FollowJointTrajectory.Result:
        """Merge the goal's trajectory like a topic message; wait (without blocking the loop) until it ends."""
        message: JointTrajectory = handle.request.trajectory
        start = self.start_time(message)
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
        if self._active is not None:
            self._active.done.set_result("preempted")
        self._active = active
        outcome = await active.done
        if self._active is active:
            self._active = None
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

    def update(self, sim_time: float) -> None:
        """Feedback, end and cancel of the active goal (called at the joint_states rate)."""
        goal = self._active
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

    def destroy(self) -> None:
        self.server.destroy()
