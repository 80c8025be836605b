"""The planner's messages as arrays, both ways: horizons and joint states in, trajectories out.

Times are seconds since the stream's epoch (``epoch_ns``, the ROS time of the planner's first clock
reading), as :class:`motion_planner.trajectory_stream.SafeStream` counts them.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from gesture_interfaces.msg import MotionHorizon
from gesture_ros.stamps import NS_PER_S, ns_to_time
from motion_planner.segment_library import PARAMETER_NAMES
from motion_planner.trajectory_stream import Chunk


def trajectory_message(chunk: Chunk, joint_names: tuple[str, ...], epoch_ns: int) -> JointTrajectory:
    """A chunk as JointTrajectory: stamp = first point (ROS time), time_from_start relative to it."""
    message = JointTrajectory()
    first = float(chunk.times[0])
    message.header.stamp = ns_to_time(max(0, epoch_ns + round(first * NS_PER_S)))
    message.joint_names = list(joint_names)
    # one constructor call per point with its fields, and the default Duration set in place (ns_to_duration's
    # divmod): each extra message object or field copy costs microseconds, at ~14 points a message
    points = []
    for t, q, v in zip(chunk.times.tolist(), chunk.positions.tolist(), chunk.velocities.tolist(), strict=True):
        point = JointTrajectoryPoint(positions=q, velocities=v)
        point.time_from_start.sec, point.time_from_start.nanosec = divmod(round(max(0.0, t - first) * NS_PER_S),
                                                                          NS_PER_S)
        points.append(point)
    message.points = points
    return message


def horizon_arrays(message: MotionHorizon, epoch_ns: int) -> tuple[np.ndarray, np.ndarray, float, float]:
    """(means (n, 5), stddevs (n, 5), first step time, step period s), unchecked
    (:func:`motion_planner.trajectory_stream.validate_horizon` checks them)."""
    means = np.array([[getattr(m, f) for f in PARAMETER_NAMES] for m in message.mean], dtype=float)
    stddevs = np.array([[getattr(s, f) for f in PARAMETER_NAMES] for s in message.stddev], dtype=float)
    stamp = message.first_step_stamp
    first = (stamp.sec * NS_PER_S + stamp.nanosec - epoch_ns) / NS_PER_S
    period = message.step_period.sec + message.step_period.nanosec * 1e-9
    return means.reshape(-1, len(PARAMETER_NAMES)), stddevs.reshape(-1, len(PARAMETER_NAMES)), first, period


def joint_state_arrays(message: JointState, joint_index: Mapping[str, int], epoch_ns: int,
                       now: float) -> tuple[float, np.ndarray, np.ndarray] | None:
    """(stream time, positions, velocities) of the streamed joints (``joint_index``: name -> index); None
    if the message lacks one or holds a non-finite value (a bad message never drives a re-plan). An
    unstamped message, or one stamped on another clock (more than 1 s old or ahead), counts as now."""
    q, v = np.full(len(joint_index), np.nan), np.zeros(len(joint_index))
    velocities = message.velocity if len(message.velocity) == len(message.name) else None
    for k, name in enumerate(message.name):
        j = joint_index.get(name)
        if j is not None and k < len(message.position):
            q[j] = message.position[k]
            if velocities is not None:
                v[j] = velocities[k]
    if not (np.all(np.isfinite(q)) and np.all(np.isfinite(v))):
        return None
    stamp_ns = message.header.stamp.sec * NS_PER_S + message.header.stamp.nanosec
    t = (stamp_ns - epoch_ns) / NS_PER_S if stamp_ns else now
    if not now - 1.0 <= t <= now + 0.05:
        t = now
    return t, q, v
