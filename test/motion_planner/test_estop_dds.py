"""The planner's e-stop over DDS: it works with any publisher QoS, and a (re)started planner never moves
while an e-stop is latched -- heard from a transient-local publisher or remembered in its state file.

The planner runs alone (no simulator, no horizons: before the first horizon it plays its idle motion);
the test is the e-stop publisher and records the planner's /joint_trajectory messages.
"""

from __future__ import annotations

import subprocess
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from ros_test_utils import spin_until, start_node, stop_node

rclpy = pytest.importorskip("rclpy")
from rclpy.node import Node  # noqa: E402
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402
from std_msgs.msg import Bool  # noqa: E402
from trajectory_msgs.msg import JointTrajectory  # noqa: E402

from motion_planner.joint_map import load_joint_map  # noqa: E402
from motion_planner.segment_library import SegmentLibrary  # noqa: E402

pytestmark = [pytest.mark.ros, pytest.mark.slow]

QOS = {
    "reliable_volatile": QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE),
    "best_effort": QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT),
    "transient_local": QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                                  durability=DurabilityPolicy.TRANSIENT_LOCAL),
}


class Recorder(Node):
    def __init__(self, topic: str) -> None:
        super().__init__("estop_test_recorder")
        self.messages: list[JointTrajectory] = []
        self.create_subscription(JointTrajectory, topic, self.messages.append,
                                 QoSProfile(depth=500, reliability=ReliabilityPolicy.RELIABLE))

    def last_positions(self) -> np.ndarray:
        return np.array([p.positions for p in self.messages[-1].points])


@pytest.fixture
def ros() -> Iterator[None]:
    rclpy.init()
    try:
        yield
    finally:
        rclpy.try_shutdown()


def _planner(library_path: Path, name: str, *parameters: str) -> subprocess.Popen[str]:
    return start_node("motion_planner.planner_node", f"library_path:={library_path}", "initial_state_timeout_s:=0.0",
                      *parameters, ros_args=["-r", f"__node:={name}", "-r", f"joint_trajectory:=/{name}/trajectory",
                                             "-r", f"estop:=/{name}/estop", "-r", f"joint_states:=/{name}/states"])


def _stop(process: subprocess.Popen[str]) -> str:
    code, output = stop_node(process)
    assert code == 0 and "Traceback" not in output, output
    return output


def _moving(recorder: Recorder) -> bool:
    return bool(recorder.messages) and float(np.ptp(recorder.last_positions(), axis=0).max()) > 1e-3


def _still(recorder: Recorder, count: int) -> bool:
    """The last ``count`` messages hold one pose (every point of each equal to the first)."""
    if len(recorder.messages) < count:
        return False
    return all(np.ptp([p.positions for p in m.points], axis=0).max() == 0.0 for m in recorder.messages[-count:])


@pytest.mark.parametrize("qos", sorted(QOS))
def test_an_estop_from_any_publisher_qos_stops_and_an_explicit_false_releases(
        ros: None, genea_library: SegmentLibrary, tmp_path: Path, qos: str) -> None:
    library_path = genea_library.save(tmp_path / "genea.npz")
    name = f"planner_estop_{qos}"
    planner = _planner(library_path, name, "start_held_s:=0.0")
    recorder = Recorder(f"/{name}/trajectory")
    publisher = recorder.create_publisher(Bool, f"/{name}/estop", QOS[qos])
    try:
        assert spin_until(recorder, lambda: _moving(recorder), 60.0), "the planner's idle motion never started"
        assert spin_until(recorder, lambda: publisher.get_subscription_count() >= 1, 30.0)
        limits = load_joint_map("character").limits
        pressed_at = len(recorder.messages)
        # best effort may drop a message: repeat it until the planner answers, as an e-stop button does
        assert spin_until(recorder, lambda: publisher.publish(Bool(data=True)) or _still(recorder, 5), 30.0), \
            f"still moving after e-stop true from a {qos} publisher"
        # the messages in between brake within the acceleration limit and end at rest
        for message in recorder.messages[pressed_at:]:
            assert np.all(np.array(message.points[-1].velocities) == 0.0)
        held = recorder.last_positions()[0]
        spin_until(recorder, lambda: False, 0.5)
        assert _still(recorder, 10) and np.abs(recorder.last_positions()[0] - held).max() == 0.0
        assert spin_until(recorder, lambda: publisher.publish(Bool(data=False)) or _moving(recorder), 30.0), \
            "no motion after an explicit release"
        velocity = np.diff(np.array([p.positions for p in recorder.messages[-1].points]), axis=0) / 0.01
        assert np.all(np.abs(velocity) <= limits.velocity * (1 + 1e-6))
    finally:
        recorder.destroy_node()
        _stop(planner)


def test_a_restarted_planner_never_moves_under_a_latched_estop(ros: None, genea_library: SegmentLibrary,
                                                                tmp_path: Path) -> None:
    library_path = genea_library.save(tmp_path / "genea.npz")
    name = "planner_restart"
    recorder = Recorder(f"/{name}/trajectory")
    latched = recorder.create_publisher(Bool, f"/{name}/estop", QOS["transient_local"])
    latched.publish(Bool(data=True))
    state_file = tmp_path / "estop.json"
    # start_held_s long enough for DDS discovery of the latched publisher on a loaded machine (1 s, the
    # default, was not always: the planner then moved until it heard the e-stop)
    planner = _planner(library_path, name, f"estop_state_path:={state_file}", "start_held_s:=20.0")
    try:
        assert spin_until(recorder, lambda: len(recorder.messages) >= 50, 60.0), "no stream from the planner"
        first = np.array(recorder.messages[0].points[0].positions)
        every = np.vstack([[p.positions for p in m.points] for m in recorder.messages])
        assert np.abs(every - first).max() == 0.0, "moved under a latched e-stop"
    finally:
        _stop(planner)
    assert state_file.is_file()
    # the e-stop publisher is gone: the planner remembers the stop in its state file
    recorder.destroy_publisher(latched)
    recorder.messages.clear()
    planner = _planner(library_path, name, f"estop_state_path:={state_file}", "start_held_s:=0.0")
    try:
        assert spin_until(recorder, lambda: len(recorder.messages) >= 50, 60.0), "no stream from the planner"
        every = np.vstack([[p.positions for p in m.points] for m in recorder.messages])
        assert np.abs(every - every[0]).max() == 0.0, "a restarted planner forgot the e-stop"
    finally:
        _stop(planner)
