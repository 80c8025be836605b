"""The planner's serialised trajectory (what the node publishes in topic mode) is the JointTrajectory message
trajectory_message builds, field for field, for any joint count and name lengths (every CDR alignment case);
the horizon bytes it takes read as the MotionHorizon message they serialise, and bad bytes name their field."""

from __future__ import annotations

import numpy as np
import pytest
from rclpy.serialization import deserialize_message, serialize_message
from trajectory_msgs.msg import JointTrajectory

from gesture_interfaces.msg import MotionHorizon, MotionParameters
from gesture_ros.cdr import CdrError
from motion_planner.ros_messages import horizon_from_cdr, trajectory_cdr, trajectory_message
from motion_planner.segment_library import PARAMETER_NAMES
from motion_planner.trajectory_stream import Chunk
from motion_planner.watchdog import SafetyMode


@pytest.mark.parametrize("joints", [0, 1, 3, 20])
def test_serialised_trajectory_is_the_message(joints: int) -> None:
    rng = np.random.default_rng(joints)
    n = 14
    chunk = Chunk(12.3456789 + 0.01 * np.arange(n), rng.normal(size=(n, joints)), rng.normal(size=(n, joints)),
                  SafetyMode.RUNNING, 10)
    names = tuple("j" * (k % 4 + 1) + str(k) for k in range(joints))  # string lengths 2-6: every padding
    epoch_ns = 1_700_000_000_987_654_321
    expected = trajectory_message(chunk, names, epoch_ns)
    got = deserialize_message(trajectory_cdr(chunk, names, epoch_ns), JointTrajectory)
    assert got == expected
    assert got.header.stamp.sec == 1_700_000_013 and len(got.points) == n
    assert list(got.points[-1].positions) == chunk.positions[-1].tolist()


def horizon(steps: int, reading: str = "magnitude", frame_id: str = "") -> MotionHorizon:
    message = MotionHorizon()
    message.header.stamp.sec, message.header.frame_id = 1_700_000_020, frame_id
    message.first_step_stamp.sec, message.first_step_stamp.nanosec = 1_700_000_021, 500_000_000
    message.step_period.nanosec = 333_333_333
    message.mean = [MotionParameters(temporal_extent_s=0.5 + k, log_displacement=-2.0, log_velocity=-1.0 - k,
                                     log_acceleration=1.5, log_curvature=0.25) for k in range(steps)]
    message.stddev = [MotionParameters(temporal_extent_s=0.1, log_displacement=0.2, log_velocity=0.3,
                                       log_acceleration=0.4, log_curvature=0.5) for _ in range(steps)]
    message.model_name, message.inference_mode, message.parameter_reading = "default:HMM", "alpha", reading
    message.last_syllable_seq, message.in_silence = 7, True
    return message


@pytest.mark.parametrize("steps, reading, frame_id", [(9, "magnitude", ""), (0, "", "base"), (1, "printed", "ab")])
def test_horizon_bytes_read_as_the_message_says(steps: int, reading: str, frame_id: str) -> None:
    epoch_ns = 1_700_000_000_000_000_000
    got = horizon_from_cdr(serialize_message(horizon(steps, reading, frame_id)), epoch_ns)
    assert got.means.shape == got.stddevs.shape == (steps, len(PARAMETER_NAMES))
    if steps:  # columns in the planner's order (T, V, D, A, C), whatever the message's field order
        assert got.means[1 if steps > 1 else 0].tolist() == pytest.approx(
            [0.5 + min(steps - 1, 1), -1.0 - min(steps - 1, 1), -2.0, 1.5, 0.25])
        assert got.stddevs[0].tolist() == pytest.approx([0.1, 0.3, 0.2, 0.4, 0.5])
    assert got.first_step_time == pytest.approx(21.5) and got.step_period_s == pytest.approx(1 / 3)
    assert (got.parameter_reading, got.in_silence) == (reading, True)


def test_bad_horizon_bytes_name_the_field() -> None:
    data = serialize_message(horizon(9))
    with pytest.raises(CdrError, match=r"MotionHorizon\.mean: needs 180 bytes"):
        horizon_from_cdr(data[:80], 0)  # cut inside the means
    with pytest.raises(CdrError, match="encapsulation"):
        horizon_from_cdr(b"\x00\x00" + data[2:], 0)  # big endian: not what this reader takes
    with pytest.raises(CdrError, match="after its last field"):
        horizon_from_cdr(data + bytes(16), 0)
