"""The planner's messages as arrays, both ways: horizons and joint states in, trajectories out.

Times are seconds since the stream's epoch (``epoch_ns``, the ROS time of the planner's first clock
reading), as :class:`motion_planner.trajectory_stream.SafeStream` counts them.
"""

from __future__ import annotations

import struct
from collections.abc import Mapping, Sequence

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


def trajectory_cdr(chunk: Chunk, joint_names: Sequence[str], epoch_ns: int) -> bytes:
    """:func:`trajectory_message` serialised as a publisher sends it (CDR, little endian): what
    ``Publisher.publish`` takes as bytes without building a message object per point and converting it
    (~20 us per point, 100 points per second of stream). ``deserialize_message`` of it equals the message
    (test_ros_messages.py)."""
    out = bytearray(b"\x00\x01\x00\x00")  # encapsulation: CDR, little endian; alignment counts after it

    def align(size: int) -> None:
        out.extend(bytes(-(len(out) - 4) % size))

    def string(text: str) -> None:
        data = text.encode()
        align(4)
        out.extend(struct.pack("<I", len(data) + 1))
        out.extend(data + b"\x00")

    first = float(chunk.times[0])
    stamp_ns = max(0, epoch_ns + round(first * NS_PER_S))
    out.extend(struct.pack("<iI", *divmod(stamp_ns, NS_PER_S)))  # header.stamp
    string("")  # header.frame_id
    align(4)
    out.extend(struct.pack("<I", len(joint_names)))
    for name in joint_names:
        string(name)
    positions = np.ascontiguousarray(chunk.positions, dtype="<f8")
    velocities = np.ascontiguousarray(chunk.velocities, dtype="<f8")
    joints = positions.shape[1]
    align(4)
    out.extend(struct.pack("<I", len(chunk.times)))
    count = struct.pack("<I", joints)
    for k, t in enumerate(chunk.times.tolist()):
        for values in (positions[k], velocities[k]):
            align(4)
            out.extend(count)
            if joints:
                align(8)
                out.extend(values.tobytes())
        align(4)
        # accelerations and effort empty, then time_from_start as trajectory_message rounds it
        out.extend(struct.pack("<IIiI", 0, 0, *divmod(round(max(0.0, t - first) * NS_PER_S), NS_PER_S)))
    return bytes(out)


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
