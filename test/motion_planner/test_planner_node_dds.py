"""Real DDS run: the planner node and the MuJoCo simulator node as processes, this test as the speech side.

The test publishes horizons, records every /joint_trajectory message and /joint_states, and checks what
a user relies on: the executed stream (messages merged with replace-the-future semantics) never exceeds
a URDF limit, velocities and accelerations included (finite differences across messages); the
simulated humanoid follows it; the watchdog brings the robot to rest when horizons stop; the e-stop
stops it within the acceleration limits and holds until released.
"""

from __future__ import annotations

import subprocess
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np
import pytest

from ros_test_utils import check_streamed_points, start_node, stop_node

rclpy = pytest.importorskip("rclpy")
from rclpy.node import Node  # noqa: E402
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Bool  # noqa: E402
from trajectory_msgs.msg import JointTrajectory  # noqa: E402

from gesture_interfaces.msg import MotionHorizon, MotionParameters  # noqa: E402
from gesture_motion.limits import JointLimitArrays  # noqa: E402
from motion_planner.joint_map import load_joint_map  # noqa: E402
from motion_planner.segment_library import PARAMETER_NAMES, SegmentLibrary  # noqa: E402
from motion_planner.trajectory_stream import ExecutedTrajectory  # noqa: E402

pytestmark = [pytest.mark.ros, pytest.mark.slow]

DT = 0.01
WATCHDOG_TIMEOUT_S, WATCHDOG_HOLD_S, REST_SPEED = 0.4, 0.6, 1.0
# longer than the default 0.1 s: on a loaded 2-core machine the node process can be starved for more
# than 0.1 s, and a receiver that runs out of points holds (what is tested here is the stream's content)
LOOKAHEAD_S = 0.3


EPOCH_NS = time.time_ns()  # test times are seconds since this (float seconds since 1970 lose the 10 ms grid)


def _stamp_s(stamp: object) -> float:
    return (stamp.sec * 1_000_000_000 + stamp.nanosec - EPOCH_NS) * 1e-9  # type: ignore[attr-defined]


class SpeechSide(Node):
    """Publishes horizons and the e-stop; records trajectories and joint states."""

    def __init__(self, library: SegmentLibrary) -> None:
        super().__init__("planner_test_client")
        reliable = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.horizon_publisher = self.create_publisher(MotionHorizon, "/gesture/horizon", reliable)
        self.estop_publisher = self.create_publisher(Bool, "/motion_planner/estop_in", latched)
        # the operator's panel says its state from the start (latched): a starting planner that sees an e-stop
        # publisher holds until it has heard it
        self.estop_publisher.publish(Bool(data=False))
        self.trajectories: list[JointTrajectory] = []
        self.states: list[JointState] = []
        self.create_subscription(JointTrajectory, "/joint_trajectory", self.trajectories.append,
                                 QoSProfile(depth=200, reliability=ReliabilityPolicy.RELIABLE))
        self.create_subscription(JointState, "/joint_states", self.states.append, 200)
        # a lively prediction: the library's 80th percentile of every parameter
        self.means = np.quantile(library.parameters, 0.8, axis=0)
        self.publish_horizons = True
        self.last_horizon_sent = 0.0
        self.create_timer(1.0 / 3.0, self.on_horizon_timer)

    def now_s(self) -> float:
        return (self.get_clock().now().nanoseconds - EPOCH_NS) * 1e-9

    def on_horizon_timer(self) -> None:
        if not self.publish_horizons:
            return
        message = MotionHorizon()
        now_ns = self.get_clock().now().nanoseconds
        message.header.stamp.sec, message.header.stamp.nanosec = divmod(now_ns, 1_000_000_000)
        message.first_step_stamp = message.header.stamp
        message.step_period.nanosec = 333_333_333
        row = MotionParameters(**{name: float(v) for name, v in zip(PARAMETER_NAMES, self.means, strict=True)})
        spread = MotionParameters(**{name: 0.1 for name in PARAMETER_NAMES})
        message.mean = [row] * 9
        message.stddev = [spread] * 9
        message.model_name = "test"
        self.horizon_publisher.publish(message)
        self.last_horizon_sent = (now_ns - EPOCH_NS) * 1e-9

    def estop(self, active: bool) -> None:
        self.estop_publisher.publish(Bool(data=active))

    def executed(self, since: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
        merged = ExecutedTrajectory()
        for message in self.trajectories:
            t0 = _stamp_s(message.header.stamp)
            times = np.array([t0 + p.time_from_start.sec + p.time_from_start.nanosec * 1e-9 for p in message.points])
            merged.merge(times, np.array([p.positions for p in message.points]))
        times, positions = merged.arrays()
        keep = times >= since
        return times[keep], positions[keep]

    def spin_for(self, seconds: float, until: Callable[[], bool] | None = None) -> bool:
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            rclpy.spin_once(self, timeout_sec=0.005)
            if until is not None and until():
                return True
        return until is None


def _start(module: str, *arguments: str) -> subprocess.Popen[str]:
    return start_node(module, ros_args=arguments)


def _stop(process: subprocess.Popen[str]) -> str:
    return stop_node(process)[1]


@pytest.fixture(scope="module")
def running(genea_library: SegmentLibrary, tmp_path_factory: pytest.TempPathFactory,
            repo_root: Path) -> Iterator[tuple[SpeechSide, subprocess.Popen[str]]]:
    library_path = genea_library.save(tmp_path_factory.mktemp("library") / "genea.npz")
    rclpy.init()
    simulator = _start("gesture_sim.simulator_node", "-r", "joint_trajectory:=/joint_trajectory",
                       "-r", "joint_states:=/joint_states")
    planner = _start("motion_planner.planner_node", "--params-file", str(repo_root / "config" / "motion_planner.yaml"),
                     "-p", f"library_path:={library_path}", "-p", f"watchdog_timeout_s:={WATCHDOG_TIMEOUT_S}",
                     "-p", f"watchdog_hold_s:={WATCHDOG_HOLD_S}", "-p", f"rest_speed_rad_s:={REST_SPEED}",
                     "-p", "initial_state_timeout_s:=5.0", "-p", f"lookahead_s:={LOOKAHEAD_S}",
                     # these tests check the commanded stream point by point; a closed-loop re-plan (a simulator
                     # starved by a busy machine) restarts it from the measured state, a step by design
                     # (test_stream_safety and bench_fault_matrix cover the closed loop)
                     "-p", "replan_tolerance_rad:=0.0",
                     "-r", "horizon:=/gesture/horizon", "-r", "joint_trajectory:=/joint_trajectory",
                     "-r", "joint_states:=/joint_states", "-r", "estop:=/motion_planner/estop_in")
    client = SpeechSide(genea_library)
    try:
        started = client.spin_for(30.0, lambda: len(client.trajectories) > 20)
        assert started, "no trajectory from the planner:\n" + _stop(planner) + _stop(simulator)
        yield client, planner
    finally:
        client.destroy_node()
        for process in (planner, simulator):
            output = _stop(process)
            print(output)  # shown when a test fails
            assert "Traceback" not in output, output
        rclpy.try_shutdown()


Running = tuple[SpeechSide, subprocess.Popen[str]]


@pytest.fixture(scope="module")
def limits() -> JointLimitArrays:
    return load_joint_map("character").limits


def _check_executed(times: np.ndarray, positions: np.ndarray, limits: JointLimitArrays) -> None:
    check_streamed_points(times, positions, limits, DT)


def test_stream_follows_limits_and_the_humanoid_tracks_it(running: Running, limits: JointLimitArrays) -> None:
    client, planner = running
    start = client.now_s()
    client.spin_for(4.0)
    assert planner.poll() is None
    times, positions = client.executed(since=start)
    # the stream's content, not its message rate (bench/bench_planner_node.py measures rate and jitter): a
    # point every 10 ms (_check_executed: no hole) over most of the 4 s, however late messages came in
    assert times.size and times[-1] - times[0] > 3.0, \
        f"the executed points cover {times[-1] - times[0] if times.size else 0:.2f} s of the 4 s streamed"
    _check_executed(times, positions, limits)
    speed = np.abs(np.diff(positions, axis=0)).max() / DT
    assert speed > 0.2, f"the humanoid barely moves (peak joint speed {speed:.3f} rad/s) while horizons arrive"
    # the simulator's measured joints follow the stream (same ROS clock)
    names = client.trajectories[-1].joint_names
    stamps, measured = [], []
    for state in client.states:
        t = _stamp_s(state.header.stamp)
        if times[0] + 0.5 <= t <= times[-1]:
            stamps.append(t)
            measured.append([state.position[list(state.name).index(n)] for n in names])
    # 100 Hz nominal; a starved test process drops some of them (keep-last queue), and the tracking check
    # only needs enough samples spread over the stream
    assert len(stamps) > 50 and stamps[-1] - stamps[0] > 2.0, \
        f"only {len(stamps)} joint_states over {stamps[-1] - stamps[0] if stamps else 0:.2f} s while streaming"
    planned = np.stack([np.interp(stamps, times, positions[:, j]) for j in range(positions.shape[1])], axis=1)
    # per sample, the worst joint: the humanoid follows the stream most of the time. A message delayed past
    # its braking tail on a starved machine is one the simulator rejects (the arm then brakes on the
    # previous tail and rejoins the stream): those stretches are the fault matrix's subject
    # (bench/bench_fault_matrix.py: executed motion under late messages), not this test's
    error = np.abs(np.array(measured) - planned).max(axis=1)
    median, p75 = np.percentile(error, [50, 75])
    print(f"tracking error per sample: median {median:.4f} rad, p75 {p75:.4f}, max {error.max():.4f}")
    assert median < 0.05 and p75 < 0.1, f"tracking error median {median:.4f} rad, p75 {p75:.4f} rad"


def test_watchdog_holds_then_rests_when_horizons_stop(running: Running, limits: JointLimitArrays) -> None:
    client, _ = running
    client.spin_for(1.0)
    client.publish_horizons = False
    stopped_at = client.last_horizon_sent
    rest = load_joint_map("character").rest_pose
    client.spin_for(8.0, lambda: len(client.trajectories) > 0 and np.abs(
        np.array(client.trajectories[-1].points[-1].positions) - rest).max() < 1e-3)
    times, positions = client.executed(since=stopped_at - 0.5)
    _check_executed(times, positions, limits)
    speed = np.abs(np.diff(positions, axis=0)).max(axis=1) / DT
    t = times[1:]
    # the watchdog runs on the planner's arrival time of the last horizon, which a loaded machine delays by
    # DDS delivery and scheduling: the hold is located in the executed points, then checked against the spec
    after_timeout = t > stopped_at + WATCHDOG_TIMEOUT_S
    still = after_timeout & (speed < 1e-9)
    assert still.any(), f"never still after the watchdog timeout: peak speed {speed[after_timeout].min():.4f} rad/s"
    hold_start = float(t[np.argmax(still)])
    moving_again = (t > hold_start) & (speed >= 1e-9)
    assert moving_again.any(), "no ramp to the rest pose after the hold"
    hold_end = float(t[np.argmax(moving_again)])  # the rest ramp starts watchdog_hold_s after the timeout
    tripped_at = hold_end - WATCHDOG_HOLD_S
    # tripped no earlier than the timeout after the last horizon sent (0.5 s allowance for its delivery)
    assert -0.02 <= tripped_at - (stopped_at + WATCHDOG_TIMEOUT_S) < 0.5, (tripped_at, stopped_at)
    # hold: velocity zero from shortly after the trip (stop ramp <= v/a = 3/15 s) until the rest ramp starts
    assert hold_start - tripped_at <= 0.25, f"still moving {hold_start - tripped_at:.3f} s after the watchdog tripped"
    hold = (t >= hold_start) & (t < hold_end)
    assert hold.sum() > 10 and speed[hold].max() < 1e-9, f"not holding: peak speed {speed[hold].max():.4f} rad/s"
    # then the ramp to the rest pose (within the limits: checked above), ending there at rest
    ramp = t >= hold_end
    assert speed[ramp].max() > 0.05, "no ramp to the rest pose after the hold"
    # rest_speed_rad_s bounds every joint (not a whole-body orientation speed)
    assert speed[ramp].max() <= REST_SPEED + 1e-6, f"rest ramp at {speed[ramp].max():.4f} rad/s > {REST_SPEED}"
    assert np.abs(positions[-1] - rest).max() < 1e-3, "did not reach the rest pose"
    client.publish_horizons = True
    resumed_at = client.now_s()
    client.spin_for(2.5)
    times, positions = client.executed(since=resumed_at)
    assert np.abs(np.diff(positions, axis=0)).max() / DT > 0.1, "motion did not resume with the horizons"
    _check_executed(*client.executed(since=stopped_at - 0.5), limits)


def test_estop_stops_within_acceleration_limits_and_holds(running: Running, limits: JointLimitArrays) -> None:
    client, _ = running
    client.spin_for(1.5)
    pressed = client.now_s()
    client.estop(True)
    client.spin_for(2.0)  # horizons keep arriving: they must not restart the motion
    released = client.now_s()
    client.estop(False)
    client.spin_for(2.0)
    times, positions = client.executed(since=pressed - 0.5)
    _check_executed(times, positions, limits)
    velocity = np.diff(positions, axis=0) / DT
    t = times[1:]
    v_at_press = np.abs(velocity[np.searchsorted(t, pressed)])
    braking_s = float(np.max(v_at_press / limits.acceleration))
    # 0.5 s: DDS delivery of the e-stop and a starved planner process on a loaded machine (the e-stop's
    # latency is a benchmark's number; here: it brakes within the limits, then holds)
    still = (t > pressed + braking_s + 0.5) & (t < released)
    assert still.sum() > 100 and np.abs(velocity[still]).max() < 1e-9, \
        f"moving during the e-stop (braking {braking_s:.3f} s): {np.abs(velocity[still]).max():.4f} rad/s"
    after = t > released + 0.5
    assert np.abs(velocity[after]).max() > 0.05, "motion did not resume after release + fresh horizon"
