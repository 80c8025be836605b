"""The planner's serialised trajectory (what the node publishes in topic mode) is the JointTrajectory message
trajectory_message builds, field for field, for any joint count and name lengths (every CDR alignment case)."""

from __future__ import annotations

import numpy as np
import pytest
from rclpy.serialization import deserialize_message
from trajectory_msgs.msg import JointTrajectory

from motion_planner.ros_messages import trajectory_cdr, trajectory_message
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
