"""The simulator's FollowJointTrajectory action server over DDS, alone and driven by the planner in action mode."""

from __future__ import annotations

import subprocess
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from ros_test_utils import start_node, stop_node

rclpy = pytest.importorskip("rclpy")
from action_msgs.msg import GoalStatus  # noqa: E402
from rclpy.action import ActionClient  # noqa: E402
from rclpy.node import Node  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint  # noqa: E402

from gesture_interfaces.action import FollowJointTrajectory  # noqa: E402

pytestmark = [pytest.mark.ros, pytest.mark.slow]
Result = FollowJointTrajectory.Result


def _start(module: str, *arguments: str) -> subprocess.Popen[str]:
    return start_node(module, ros_args=arguments)


def _stop(process: subprocess.Popen[str]) -> str:
    return stop_node(process)[1]


class Client(Node):
    def __init__(self) -> None:
        super().__init__("action_test_client")
        self.action = ActionClient(self, FollowJointTrajectory, "follow_joint_trajectory")
        self.states: list[JointState] = []
        self.feedback: list[Any] = []
        self.create_subscription(JointState, "joint_states", self.states.append, 100)
        self.create_subscription(FollowJointTrajectory.Impl.FeedbackMessage,
                                 "follow_joint_trajectory/_action/feedback",
                                 lambda m: self.feedback.append(m.feedback), 100)

    def spin_until(self, condition: Callable[[], bool], timeout_s: float) -> bool:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            rclpy.spin_once(self, timeout_sec=0.01)
            if condition():
                return True
        return False

    def position(self, joint: str) -> float:
        state = self.states[-1]
        return float(state.position[list(state.name).index(joint)])

    def send(self, joints: list[str], targets: list[list[float]], step_s: float, stamp_ns: int = 0) -> Any:
        """Send a goal; returns its goal handle once accepted."""
        trajectory = JointTrajectory(joint_names=joints)
        trajectory.header.stamp.sec, trajectory.header.stamp.nanosec = divmod(stamp_ns, 1_000_000_000)
        for k, target in enumerate(targets, start=1):
            point = JointTrajectoryPoint(positions=target)
            point.time_from_start.sec, point.time_from_start.nanosec = divmod(round(k * step_s * 1e9), 1_000_000_000)
            trajectory.points.append(point)
        future = self.action.send_goal_async(FollowJointTrajectory.Goal(trajectory=trajectory))
        assert self.spin_until(future.done, 10.0), "no goal response"
        handle = future.result()
        assert handle.accepted
        return handle

    def result(self, handle: Any, timeout_s: float = 10.0) -> Any:
        future = handle.get_result_async()
        assert self.spin_until(future.done, timeout_s), "no result"
        return future.result()


@pytest.fixture(scope="module")
def simulator() -> Iterator[tuple[subprocess.Popen[str], Client]]:
    rclpy.init()
    process = _start("gesture_sim.simulator_node")
    client = Client()
    try:
        assert client.action.wait_for_server(timeout_sec=30.0), _stop(process)
        assert client.spin_until(lambda: len(client.states) > 5, 30.0)
        yield process, client
    finally:
        client.destroy_node()
        output = _stop(process)
        print(output)
        assert "Traceback" not in output, output
        rclpy.try_shutdown()


def test_goal_moves_the_joint_with_feedback_and_succeeds(simulator: tuple[subprocess.Popen[str], Client]) -> None:
    _, client = simulator
    start = client.position("left_elbow")
    targets = [[start + (0.6 - start) * k / 10] for k in range(1, 11)]
    client.feedback.clear()
    handle = client.send(["left_elbow"], targets, 0.05)
    response = client.result(handle)
    assert response.status == GoalStatus.STATUS_SUCCEEDED
    assert response.result.error_code == Result.SUCCESSFUL
    assert client.spin_until(lambda: abs(client.position("left_elbow") - 0.6) < 0.03, 10.0)
    assert len(client.feedback) > 10
    last = client.feedback[-1]
    assert list(last.joint_names) == ["left_elbow"]
    assert last.error.positions[0] == pytest.approx(last.desired.positions[0] - last.actual.positions[0])
    # control_msgs 6.x feedback.index: the point being approached, counting up to len(points) at the end
    indices = [f.index for f in client.feedback]
    assert indices == sorted(indices) and indices[-1] == len(targets) and len(set(indices)) > len(targets) // 2


@pytest.mark.parametrize("joints, stamp_offset_s, code", [
    (["no_such_joint"], 0.0, Result.INVALID_JOINTS),
    (["left_elbow", "left_elbow"], 0.0, Result.INVALID_JOINTS),
    (["left_elbow"], -100.0, Result.OLD_HEADER_TIMESTAMP),
])
def test_invalid_goals_abort_with_the_result_code(simulator: tuple[subprocess.Popen[str], Client],
                                                  joints: list[str], stamp_offset_s: float, code: int) -> None:
    _, client = simulator
    stamp_ns = 0 if stamp_offset_s == 0 else client.get_clock().now().nanoseconds + round(stamp_offset_s * 1e9)
    handle = client.send(joints, [[0.5] * len(joints)], 0.1, stamp_ns)
    response = client.result(handle)
    assert response.status == GoalStatus.STATUS_ABORTED
    assert response.result.error_code == code and response.result.error_string


def test_a_newer_goal_preempts_and_cancel_holds(simulator: tuple[subprocess.Popen[str], Client]) -> None:
    _, client = simulator
    first = client.send(["right_elbow"], [[0.8]], 3.0)
    client.spin_until(lambda: False, 0.3)
    second = client.send(["right_elbow"], [[0.2]], 3.0)
    preempted = client.result(first)
    assert preempted.status == GoalStatus.STATUS_ABORTED
    assert preempted.result.error_code == Result.INVALID_GOAL and "preempted" in preempted.result.error_string
    client.spin_until(lambda: False, 0.5)
    cancel = second.cancel_goal_async()
    assert client.spin_until(cancel.done, 5.0)
    canceled = client.result(second)
    assert canceled.status == GoalStatus.STATUS_CANCELED
    # a starved test process reads joint_states late: 0.5 s to drain the backlog and let the servo settle,
    # then the joint must stay put for 0.5 s (the canceled goal would still move it by about 0.1 rad)
    client.spin_until(lambda: False, 0.5)
    held = client.position("right_elbow")
    client.states.clear()
    client.spin_until(lambda: False, 0.5)
    assert client.states, "no joint_states after cancel"
    drift = max(abs(float(s.position[list(s.name).index("right_elbow")]) - held) for s in client.states)
    assert drift < 0.02, f"not holding after cancel: moved {drift:.3f} rad"


def test_planner_in_action_mode_drives_the_humanoid(simulator: tuple[subprocess.Popen[str], Client],
                                                    mocap_dir: Path, tmp_path: Path) -> None:
    from motion_planner.segment_library import build_library_from_bvh

    sample = mocap_dir / "genea2023_sample1.bvh"
    if not sample.is_file():
        pytest.skip(f"{sample} not found")
    library_path = build_library_from_bvh([sample], skeleton="genea2023").save(tmp_path / "genea.npz")
    _, client = simulator
    planner = _start("motion_planner.planner_node", "-p", f"library_path:={library_path}",
                     "-p", "output_mode:=action", "-p", "lookahead_s:=0.3")
    try:
        assert client.spin_until(lambda: len(client.feedback) > 0, 60.0), "no goal from the planner"
        client.feedback.clear()
        client.states.clear()
        # 4 s at the simulator's 100 Hz of feedback; a starved test process receives fewer, so it listens on
        # (up to 30 s) until the tracking check has its 200 samples
        client.spin_until(lambda: False, 4.0)
        client.spin_until(lambda: len(client.feedback) >= 200 or planner.poll() is not None, 26.0)
        assert planner.poll() is None
    finally:
        output = _stop(planner)
    assert "Traceback" not in output, output
    assert len(client.feedback) >= 200, f"{len(client.feedback)} feedback messages in 30 s:\n{output}"
    desired = np.array([f.desired.positions for f in client.feedback[50:]])
    actual = np.array([f.actual.positions for f in client.feedback[50:]])
    moving = np.flatnonzero(np.ptp(actual, axis=0) > 0.05)
    assert moving.size > 0, f"the humanoid barely moved ({np.ptp(actual, axis=0).max():.3f} rad)"
    # most of the time on the goals' plan, and every moving joint follows its goals' course; how closely a
    # starved machine tracks (goals delivered late, the planner stalled) is measured by bench_fault_matrix
    median = float(np.median(np.abs(desired - actual).max(axis=1)))
    assert median < 0.05, f"tracking error between the planner's goals and the measured joints: median {median:.4f}"
    follows = {joint: float(np.corrcoef(desired[:, joint], actual[:, joint])[0, 1]) for joint in moving}
    assert min(follows.values()) > 0.8, f"joints that do not follow their goals (correlation by index): {follows}"
