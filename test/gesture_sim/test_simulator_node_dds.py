"""Multi-process DDS tests: the simulator node runs as its own process, this test talks to it over DDS.

One process (this test) streams a sine trajectory on a shoulder and an elbow as short trajectories
that replace the future; the simulator process moves the joints; the test reads /joint_states and
compares each measured position with the commanded curve at the message's stamp.
"""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np
import pytest

import ros_test_utils

rclpy = pytest.importorskip("rclpy")
from builtin_interfaces.msg import Duration, Time  # noqa: E402
from rclpy.node import Node  # noqa: E402
from rclpy.qos import QoSProfile, ReliabilityPolicy  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_srvs.srv import Trigger  # noqa: E402
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint  # noqa: E402

pytestmark = [pytest.mark.ros, pytest.mark.slow]

JOINTS = ("left_shoulder_z", "left_elbow")
CENTRE = np.array([-0.4, 1.0])
AMPLITUDE, FREQUENCY_HZ = 0.5, 1.0


def commanded(t: np.ndarray | float) -> np.ndarray:
    """The streamed curve (rad) at ROS time ``t`` (s), shape (..., 2)."""
    phase = 2 * math.pi * FREQUENCY_HZ * np.asarray(t)[..., None]
    return CENTRE + AMPLITUDE * np.sin(phase)


def commanded_velocity(t: float) -> np.ndarray:
    return AMPLITUDE * 2 * math.pi * FREQUENCY_HZ * np.cos(2 * math.pi * FREQUENCY_HZ * t) * np.ones(2)


def start_simulator(*parameters: str) -> subprocess.Popen[str]:
    arguments = [sys.executable, "-m", "gesture_sim.simulator_node", "--ros-args"]
    for parameter in parameters:
        arguments += ["-p", parameter]
    return subprocess.Popen(arguments, env=os.environ.copy(), stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            text=True)


def stop(process: subprocess.Popen[str]) -> tuple[int, str]:
    """SIGINT (Ctrl-C), as a user or a launcher stops the node; returns (exit code, output)."""
    if process.poll() is None:
        process.send_signal(signal.SIGINT)
    try:
        output, _ = process.communicate(timeout=10)
    except subprocess.TimeoutExpired:
        process.kill()
        output, _ = process.communicate()
    return process.returncode, output


def spin_until(node: Node, condition: Callable[[], bool], timeout_s: float) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.01)
        if condition():
            return True
    return False


class Client(Node):
    """The test side: trajectory publisher, joint_states / clock subscribers, snapshot client."""

    def __init__(self) -> None:
        super().__init__("simulator_test_client")
        reliable = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        self.trajectory_publisher = self.create_publisher(JointTrajectory, "joint_trajectory", reliable)
        self.states: list[JointState] = []
        self.clock_times: list[float] = []
        self.create_subscription(JointState, "joint_states", self.states.append, 100)
        self.create_subscription(Clock, "/clock", lambda m: self.clock_times.append(
            m.clock.sec + m.clock.nanosec * 1e-9), 100)
        self.snapshot_client = self.create_client(Trigger, "/simulator/snapshot")

    def publish_chunk(self, stamp_s: float, horizon_s: float = 0.5, step_s: float = 0.02) -> None:
        """A short Hermite trajectory of the sine from ``stamp_s`` on (the future it replaces)."""
        message = JointTrajectory()
        message.header.stamp.sec, nanosec = divmod(round(stamp_s * 1e9), 1_000_000_000)
        message.header.stamp.nanosec = nanosec
        message.joint_names = list(JOINTS)
        for k in range(1, round(horizon_s / step_s) + 1):
            t = k * step_s
            point = JointTrajectoryPoint()
            point.positions = commanded(stamp_s + t).tolist()
            point.velocities = commanded_velocity(stamp_s + t).tolist()
            point.time_from_start = Duration(sec=int(t), nanosec=round((t % 1) * 1e9))
            message.points.append(point)
        self.trajectory_publisher.publish(message)

    def now_s(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9


@pytest.fixture(scope="module")
def ros_context() -> Iterator[None]:
    rclpy.init()
    yield
    rclpy.try_shutdown()


@pytest.fixture(scope="module")
def realtime_simulator(ros_context: None, tmp_path_factory: pytest.TempPathFactory) -> Iterator[
        tuple[subprocess.Popen[str], Client, Path]]:
    snapshot_dir = tmp_path_factory.mktemp("snapshots")
    process = start_simulator("publish_rate_hz:=100.0", f"snapshot_dir:={snapshot_dir}")
    client = Client()
    if not spin_until(client, lambda: len(client.states) > 5 or process.poll() is not None, 20.0):
        stop(process)
        pytest.fail("simulator published no joint_states within 20 s")
    yield process, client, snapshot_dir
    client.destroy_node()
    if process.poll() is None:
        stop(process)


def test_streamed_sine_is_tracked_over_dds(realtime_simulator: tuple[subprocess.Popen[str], Client, Path]) -> None:
    process, client, _ = realtime_simulator
    assert spin_until(client, lambda: client.trajectory_publisher.get_subscription_count() >= 1, 20.0)
    stream_start = client.now_s()
    next_chunk = stream_start
    client.states.clear()

    def settled_count() -> int:  # joint_states after the first second (the move onto the sine)
        return sum(m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 > stream_start + 1.0 for m in client.states)

    # 4 s at 100 Hz; a starved test process receives fewer joint_states (keep-last queue), so it streams on
    # (up to 20 s) until the tracking check has 100 samples after the first second
    while client.now_s() < stream_start + 4.0 or (client.now_s() < stream_start + 20.0 and settled_count() <= 100):
        if client.now_s() >= next_chunk:
            client.publish_chunk(client.now_s())
            next_chunk = max(next_chunk + 0.1, client.now_s() - 0.05)  # no burst of chunks after a starvation
        rclpy.spin_once(client, timeout_sec=0.005)
    assert process.poll() is None, "simulator exited while streaming"

    stamps = np.array([m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 for m in client.states])
    index = [list(client.states[0].name).index(j) for j in JOINTS]
    measured = np.array([[m.position[i] for i in index] for m in client.states])
    settled = stamps > stream_start + 1.0  # the first second moves from the rest pose onto the sine
    assert settled.sum() > 100, f"only {settled.sum()} joint_states after the first second"
    error = measured[settled] - commanded(stamps[settled])
    rms = np.sqrt(np.mean(error**2, axis=0))
    assert np.all(rms < 0.05), f"tracking RMS error {rms} rad (shoulder, elbow)"
    # 100 Hz of sim time: stamps 10 ms apart
    assert np.median(np.diff(stamps)) == pytest.approx(0.01, abs=1e-4)
    assert len(client.states[-1].effort) == len(client.states[-1].name)


def test_bad_trajectory_is_rejected_and_node_keeps_running(
    realtime_simulator: tuple[subprocess.Popen[str], Client, Path],
) -> None:
    process, client, _ = realtime_simulator
    bad = JointTrajectory()
    bad.joint_names = ["left_elbow", "no_such_joint"]
    bad.points.append(JointTrajectoryPoint(positions=[0.5, 0.1], time_from_start=Duration(sec=1)))
    nan = JointTrajectory()
    nan.joint_names = ["left_elbow"]
    nan.points.append(JointTrajectoryPoint(positions=[float("nan")], time_from_start=Duration(sec=1)))
    client.trajectory_publisher.publish(bad)
    client.trajectory_publisher.publish(nan)
    client.trajectory_publisher.publish(JointTrajectory())
    client.states.clear()
    assert spin_until(client, lambda: len(client.states) > 50, 20.0), "no joint_states after bad messages"
    assert process.poll() is None


def test_snapshot_service_writes_png(realtime_simulator: tuple[subprocess.Popen[str], Client, Path]) -> None:
    import imageio.v3 as iio

    _, client, snapshot_dir = realtime_simulator
    assert client.snapshot_client.wait_for_service(timeout_sec=20.0)
    response = ros_test_utils.answer(client, lambda: client.snapshot_client.call_async(Trigger.Request()), "~/snapshot")
    assert response.success, response.message
    path = Path(response.message)
    assert path.parent == snapshot_dir.resolve()
    assert iio.imread(path).shape == (240, 320, 3)


def test_parameter_sets_are_checked_and_the_node_keeps_serving(
        realtime_simulator: tuple[subprocess.Popen[str], Client, Path]) -> None:
    process, client, _ = realtime_simulator
    try:
        ros_test_utils.check_parameter_sets(client, client, "simulator", refused=[
            ("publish_rate_hz", -5.0, "out of range"),
            ("publish_rate_hz", "fast", "parameter 'publish_rate_hz': expected a number in [0.1, 10000] Hz, got a "
                                        "string 'fast'"),
            ("publish_rate_hz", 200.0, "exceeds 'control_rate_hz' (100 Hz)"),
            ("limit_policy", "banana", "parameter 'limit_policy': expected one of clamp | reject, got 'banana'"),
            ("control_rate_hz", 50.0, "read-only"),
            ("watchdog_timout_s", 1.0, "watchdog_timout_s"),
        ], accepted=("publish_rate_hz", 50.0))
        set_at = client.now_s()  # real-time mode: joint_states carry node-clock stamps

        def stamps_after_the_set() -> list[float]:
            stamps = [m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 for m in client.states]
            return [stamp for stamp in stamps if stamp > set_at + 0.1]  # queued ones from before come first

        assert spin_until(client, lambda: len(stamps_after_the_set()) > 20, 20.0), "no joint_states after the sets"
        assert np.median(np.diff(stamps_after_the_set())) == pytest.approx(0.02, abs=1e-4)  # the new rate
    finally:
        parameters = ros_test_utils.parameter_client(client, "simulator")
        assert ros_test_utils.set_parameter(client, parameters, "publish_rate_hz", 100.0).successful
    assert process.poll() is None


def test_sigint_shuts_down_cleanly(realtime_simulator: tuple[subprocess.Popen[str], Client, Path]) -> None:
    process, _, _ = realtime_simulator
    code, output = stop(process)
    assert code == 0, output
    assert "Traceback" not in output and "Failed to publish log message" not in output, output


def test_headless_fast_publishes_clock_and_stamps_in_sim_time(ros_context: None) -> None:
    client = Client()
    # long enough to still be running after discovery; stopped with SIGINT below
    process = start_simulator("headless_fast:=true", "duration_s:=100000.0")
    try:
        received = spin_until(client, lambda: len(client.clock_times) > 50 and len(client.states) > 10, 20.0)
    finally:
        code, output = stop(process)
        client.destroy_node()
    assert received, f"no /clock and joint_states from the headless simulator: {output}"
    assert code == 0, output
    assert np.all(np.diff(client.clock_times) > 0)
    # joint_states are stamped in sim time (which starts at zero), on the grid of the 100 Hz publish rate
    stamps = np.array([m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 for m in client.states])
    assert stamps.max() <= max(client.clock_times) + 0.011 and stamps.max() < 1e5
    np.testing.assert_allclose(stamps * 100, np.round(stamps * 100), atol=1e-6)


def test_duration_stops_the_node_and_finalises_video_with_audio(tmp_path: Path) -> None:
    import imageio_ffmpeg
    import soundfile

    wav = tmp_path / "tone.wav"
    rate = 16000
    soundfile.write(wav, 0.3 * np.sin(2 * np.pi * 220 * np.arange(5 * rate) / rate), rate)
    video = tmp_path / "run.mp4"
    process = start_simulator(
        "headless_fast:=true", "duration_s:=4.0", "video_fps:=15.0", f"video_path:={video}", f"audio_path:={wav}"
    )
    try:
        output, _ = process.communicate(timeout=60)  # exits by itself after 4 s of sim time
    finally:
        code, more = stop(process)
    assert code == 0, output + more
    assert "duration 4 s of sim time reached" in output
    frames, seconds = imageio_ffmpeg.count_frames_and_secs(str(video))
    assert frames == 60 and seconds == pytest.approx(4.0, abs=0.1)
    probe = subprocess.run([imageio_ffmpeg.get_ffmpeg_exe(), "-i", str(video)], capture_output=True, text=True)
    assert "Audio: aac" in probe.stderr


def test_real_time_mode_follows_an_external_clock(ros_context: None) -> None:
    """use_sim_time: no stepping before the first /clock, then stamps and trajectories follow it (here at 2x)."""
    client = Client()
    clock_publisher = client.create_publisher(Clock, "/clock", 10)
    process = start_simulator("use_sim_time:=true", "publish_rate_hz:=50.0")
    clock_origin, clock_rate = 1000.0, 2.0  # far from both 0 and the system clock's epoch seconds

    def publish_clock(seconds: float) -> None:
        clock_publisher.publish(Clock(clock=Time(sec=int(seconds), nanosec=round((seconds % 1) * 1e9))))

    try:
        matched = spin_until(client, lambda: client.trajectory_publisher.get_subscription_count() >= 1
                             or process.poll() is not None, 20.0)
        assert matched and process.poll() is None, "simulator did not start"
        spin_until(client, lambda: False, 0.5)
        assert client.states == [], "the simulator stepped before any /clock"

        wall_start = time.monotonic()
        received: list[tuple[float, JointState]] = []  # (wall time of reception, message)
        client.create_subscription(JointState, "joint_states", lambda m: received.append((time.monotonic(), m)), 100)
        trajectory_stamp = None
        published: list[tuple[float, float]] = []  # (wall time, /clock value) as published
        while (clock := clock_origin + clock_rate * (time.monotonic() - wall_start)) < clock_origin + 6.0:
            publish_clock(clock)
            published.append((time.monotonic(), clock))
            if trajectory_stamp is None and clock > clock_origin + 1.0:
                trajectory_stamp = clock + 1.0  # start 1 s of /clock from now, reach the target 1 s later
                message = JointTrajectory()
                message.header.stamp = Time(sec=int(trajectory_stamp), nanosec=round((trajectory_stamp % 1) * 1e9))
                message.joint_names = ["left_elbow"]
                message.points = [JointTrajectoryPoint(positions=[1.2], velocities=[0.0],
                                                       time_from_start=Duration(sec=1))]
            if trajectory_stamp is not None and clock < trajectory_stamp - 0.2:
                # sent again until shortly before it starts (the same absolute plan: replacing the future
                # with it changes nothing), so one message lost in delivery does not void the test
                client.trajectory_publisher.publish(message)
            rclpy.spin_once(client, timeout_sec=0.005)
        assert process.poll() is None, "simulator exited"
    finally:
        code, output = stop(process)
        client.destroy_node()
    assert code == 0, output
    assert trajectory_stamp is not None and len(received) > 100, output
    walls = np.array([w for w, _ in received])
    stamps = np.array([m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 for _, m in received])
    elbow = np.array([m.position[list(m.name).index("left_elbow")] for _, m in received])
    # stamps live on the external clock and advance with it: 2 clock seconds per wall second
    assert stamps.min() >= clock_origin and stamps.max() <= clock_origin + 6.1
    # never ahead of the newest /clock published before the state arrived (a busy machine only delays it)
    published_walls, published_clocks = np.array(published).T
    newest = published_clocks[np.searchsorted(published_walls, walls, side="right") - 1]
    assert np.all(stamps <= newest + 0.021), np.c_[stamps, newest][stamps > newest + 0.021][:5]
    # and they advance with it: in order, and past the trajectory's end (checked below). How closely sim
    # time keeps up with a 2x clock is the machine's speed (a busy one falls behind), measured by bench_sim
    assert np.all(np.diff(stamps) >= 0)
    # the trajectory ran on the external clock: still before its stamp, at the target a while after its end
    before = stamps < trajectory_stamp - 0.1
    after = stamps > trajectory_stamp + 1.5
    assert before.sum() > 10 and after.sum() > 10
    assert np.all(np.abs(elbow[before] - elbow[0]) < 0.02)
    assert np.all(np.abs(elbow[after] - 1.2) < 0.05), elbow[after]


def test_audio_shorter_than_the_run_ends_the_video_without_stopping_the_node(tmp_path: Path) -> None:
    """ffmpeg -shortest closes the pipe at the audio's end: one log line, the simulation runs on, MP4 valid."""
    import imageio_ffmpeg
    import soundfile

    wav = tmp_path / "short.wav"
    rate = 16000
    soundfile.write(wav, 0.3 * np.sin(2 * np.pi * 220 * np.arange(rate) / rate), rate)  # 1 s
    video = tmp_path / "run.mp4"
    process = start_simulator(
        "headless_fast:=true", "duration_s:=4.0", "video_fps:=15.0", f"video_path:={video}", f"audio_path:={wav}"
    )
    try:
        output, _ = process.communicate(timeout=60)
    finally:
        code, more = stop(process)
    assert code == 0, output + more
    assert "Traceback" not in output and "Broken pipe" not in output, output
    assert output.count("audio track ended") == 1, output
    assert "duration 4 s of sim time reached" in output  # it kept simulating after the video ended
    frames, seconds = imageio_ffmpeg.count_frames_and_secs(str(video))
    assert seconds == pytest.approx(1.0, abs=0.15) and frames >= 10
    probe = subprocess.run([imageio_ffmpeg.get_ffmpeg_exe(), "-i", str(video)], capture_output=True, text=True)
    assert "Video: h264" in probe.stderr and "Audio: aac" in probe.stderr


@pytest.mark.parametrize(
    ("parameter", "named"),
    [("publish_rate_hz:=-1.0", "'publish_rate_hz'"), ("limit_policy:=ignore", "'limit_policy'"),
     ("urdf_path:=/no/such.urdf", "'urdf_path'"), ("publish_rate_hz:=200.0", "'control_rate_hz'")],
)
def test_bad_parameter_is_named_and_the_node_exits(parameter: str, named: str) -> None:
    process = start_simulator(parameter)
    output, _ = process.communicate(timeout=30)
    assert process.returncode == 2
    assert named in output and "Traceback" not in output
