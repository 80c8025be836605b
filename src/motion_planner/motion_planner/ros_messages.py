"""The planner's messages as arrays, both ways: horizons and joint states in, trajectories out.

Times are seconds since the stream's epoch (``epoch_ns``, the ROS time of the planner's first clock
reading), as :class:`motion_planner.trajectory_stream.SafeStream` counts them.
"""

from __future__ import annotations

import functools
import struct
from collections.abc import Mapping, Sequence
from typing import NamedTuple

import numpy as np
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from gesture_interfaces.msg import MotionParameters
from gesture_ros.cdr import ENCAPSULATION, CdrReader, CdrWriter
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
    first = float(chunk.times[0])
    stamp_ns = max(0, epoch_ns + round(first * NS_PER_S))
    names, phase = _names_block(tuple(joint_names))
    n, joints = chunk.positions.shape
    # time_from_start as trajectory_message rounds it (half to even, like round())
    offsets_ns = np.rint(np.maximum(0.0, chunk.times - first) * NS_PER_S).astype(np.int64)
    parts = [ENCAPSULATION, struct.pack("<iI", *divmod(stamp_ns, NS_PER_S)), names, struct.pack("<I", n)]
    # a point starting 4 bytes past an 8-byte boundary ends on one: only the first can have that layout
    split = 1 if phase and n else 0
    for rows, layout in ((slice(0, split), _point_layout(joints, phase)), (slice(split, n), _point_layout(joints, 0))):
        points = np.zeros(rows.stop - rows.start, layout)
        points["positions_size"] = points["velocities_size"] = joints
        if joints:
            points["positions"] = chunk.positions[rows]
            points["velocities"] = chunk.velocities[rows]
        points["sec"], points["nanosec"] = np.divmod(offsets_ns[rows], NS_PER_S)
        parts.append(points.tobytes())
    return b"".join(parts)


@functools.lru_cache(maxsize=8)
def _names_block(joint_names: tuple[str, ...]) -> tuple[bytes, int]:
    """The bytes after the header stamp up to the points' count (frame_id "", the joint names, padding), and
    where the points start modulo 8 (their layout depends on it)."""
    writer = CdrWriter()
    writer.time(0, 0)  # the stamp's place: each message writes its own
    writer.string("")  # frame_id
    writer.u32(len(joint_names))
    for name in joint_names:
        writer.string(name)
    writer.u32(0)  # the points' count's place (aligned to 4 after the names)
    data = writer.bytes()
    offset = len(data) - len(ENCAPSULATION)  # the points follow the count
    return data[len(ENCAPSULATION) + 8:-4], offset % 8


@functools.lru_cache(maxsize=8)
def _point_layout(joints: int, phase: int) -> np.dtype:
    """One JointTrajectoryPoint in CDR as a numpy record, starting ``phase`` (0 or 4) bytes past an 8-byte
    boundary: positions and velocities (size, then the doubles on an 8-byte boundary), empty accelerations and
    effort, time_from_start. With joints, it ends on an 8-byte boundary (the next point has phase 0)."""
    fields: list[tuple[str, str | tuple[str, int], int]] = []
    offset = phase
    for name in ("positions", "velocities"):
        fields.append((name + "_size", "<u4", offset))
        offset += 4
        if joints:
            offset += -offset % 8
            fields.append((name, ("<f8", joints), offset))
            offset += 8 * joints
    fields += [("accelerations_size", "<u4", offset), ("effort_size", "<u4", offset + 4), ("sec", "<i4", offset + 8),
               ("nanosec", "<u4", offset + 12)]
    size = offset + 16 - phase
    return np.dtype({"names": [f[0] for f in fields], "formats": [f[1] for f in fields],
                     "offsets": [f[2] - phase for f in fields], "itemsize": size})


class ReceivedHorizon(NamedTuple):
    """A MotionHorizon's fields as the planner uses them, unchecked
    (:func:`motion_planner.trajectory_stream.validate_horizon` checks them)."""

    #: (n, 5) in :data:`PARAMETER_NAMES` order
    means: np.ndarray
    stddevs: np.ndarray
    #: step 0's start, seconds since the stream's epoch
    first_step_time: float
    step_period_s: float
    parameter_reading: str
    in_silence: bool


#: for each of :data:`PARAMETER_NAMES`, its place among the MotionParameters message's fields
_MESSAGE_COLUMNS = [list(MotionParameters.get_fields_and_field_types()).index(name) for name in PARAMETER_NAMES]


def horizon_from_cdr(data: bytes | memoryview, epoch_ns: int) -> ReceivedHorizon:
    """A MotionHorizon as a raw subscription takes it (CDR bytes), read field by field without a message
    object per step; :class:`gesture_ros.cdr.CdrError` names the field of bytes that do not fit."""
    reader = CdrReader(data, "MotionHorizon")
    reader.time_ns("header.stamp")
    reader.string("header.frame_id")
    first_ns = reader.time_ns("first_step_stamp")
    period_ns = reader.time_ns("step_period")
    columns = len(_MESSAGE_COLUMNS)
    means = reader.float32_rows(columns, "mean")[:, _MESSAGE_COLUMNS]
    stddevs = reader.float32_rows(columns, "stddev")[:, _MESSAGE_COLUMNS]
    reader.string("model_name")
    reader.string("inference_mode")
    reading = reader.string("parameter_reading")
    reader.u32("last_syllable_seq")
    in_silence = reader.boolean("in_silence")
    reader.end()
    return ReceivedHorizon(means, stddevs, (first_ns - epoch_ns) / NS_PER_S, period_ns / NS_PER_S, reading,
                           in_silence)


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
