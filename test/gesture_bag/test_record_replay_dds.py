"""Record and replay over real DDS: the recorder and player run as their own processes.

Recording: this test publishes SyllableProsody and JointState messages (and a latched topic
published *before* the recorder starts), stops the recorder with SIGINT or SIGTERM and reads the
bag back with rosbags' reader. Replay: a bag written here with known 50 ms spacing is played at
rate 1 and at rate 4 with /clock; the arrival intervals and the clock are checked with tolerances
wide enough for a loaded 2-core machine (a wrong rate is off by 100 % or more).
"""

from __future__ import annotations

import signal
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")
from rclpy.node import Node  # noqa: E402
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402
from rclpy.serialization import deserialize_message, serialize_message  # noqa: E402
from rosbags.rosbag2 import Reader  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import String  # noqa: E402

from gesture_bag.bag_io import BagReader, BagWriter, make_qos  # noqa: E402
from gesture_interfaces.msg import SyllableProsody  # noqa: E402
from ros_test_utils import answer, check_parameter_sets, spin_until, start_node, stop_node, wait_exit  # noqa: E402

pytestmark = [pytest.mark.ros, pytest.mark.slow]

SYLLABLE = "gesture_interfaces/msg/SyllableProsody"
N_MESSAGES = 12
INTERVAL_S = 0.05
RECORDER, PLAYER = "gesture_bag.recorder_node", "gesture_bag.player_node"


@pytest.fixture(scope="module")
def node() -> Iterator[Node]:
    rclpy.init()
    test_node = Node("bag_test_client")
    yield test_node
    test_node.destroy_node()
    rclpy.try_shutdown()


@pytest.mark.parametrize(("storage", "stop_signal", "selection"), [
    ("mcap", signal.SIGINT, "topics:=['/test/latched']"),  # the pipeline's topics plus one named
    ("sqlite3", signal.SIGTERM, "all_topics:=true"),  # whatever appears in the graph
])
def test_recorder_writes_a_valid_bag_over_dds(node: Node, tmp_path: Path, storage: str, stop_signal: int,
                                              selection: str) -> None:
    reliable = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
    latched_qos = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
    syllables = node.create_publisher(SyllableProsody, "/speech/syllables", reliable)
    joints = node.create_publisher(JointState, "/joint_states", reliable)
    latched = node.create_publisher(String, "/test/latched", latched_qos)
    latched.publish(String(data="published before the recorder started"))
    bag = tmp_path / "run"
    recorder = start_node(RECORDER, f"output:={bag}", f"storage:={storage}", "discovery_period_s:=0.2", selection)
    try:
        matched = spin_until(node, lambda: syllables.get_subscription_count() >= 1
                             and joints.get_subscription_count() >= 1 and latched.get_subscription_count() >= 1, 15.0)
        assert matched, "recorder did not subscribe within 15 s"
        for k in range(N_MESSAGES):
            syllables.publish(SyllableProsody(seq=k, mean_f0_hz=100.0 + k))
            joints.publish(JointState(name=["left_elbow"], position=[0.1 * k]))
            spin_until(node, lambda: False, 0.01)
        # let the last messages arrive: nothing tells when the recorder has taken them, and a recorder
        # process starved on a loaded machine takes them late (a stop before that loses them)
        spin_until(node, lambda: False, 1.5)
    finally:
        code, output = stop_node(recorder, stop_signal)
        for publisher in (syllables, joints, latched):
            node.destroy_publisher(publisher)
    assert code == 0, output
    assert "Traceback" not in output, output
    assert f"/speech/syllables: {N_MESSAGES}" in output  # per-topic counts at the end

    with Reader(bag) as reader:  # rosbags' own reader: the file is finalised and valid
        topics = {c.topic: c for c in reader.connections}
        assert {t: (c.msgtype, c.msgcount) for t, c in topics.items()} == {
            "/speech/syllables": (SYLLABLE, N_MESSAGES),
            "/joint_states": ("sensor_msgs/msg/JointState", N_MESSAGES),
            "/test/latched": ("std_msgs/msg/String", 1),
        }
        assert "float32 mean_f0_hz" in topics["/speech/syllables"].msgdef.data
        assert "MSG: std_msgs/Header" in topics["/joint_states"].msgdef.data
        stamps = [timestamp for _, timestamp, _ in reader.messages()]
        assert stamps == sorted(stamps)
        seqs = [deserialize_message(data, SyllableProsody).seq
                for connection, _, data in reader.messages() if connection.topic == "/speech/syllables"]
        assert seqs == list(range(N_MESSAGES))
        positions = [deserialize_message(data, JointState).position[0]
                     for connection, _, data in reader.messages() if connection.topic == "/joint_states"]
        assert positions == pytest.approx([0.1 * k for k in range(N_MESSAGES)])
    with BagReader(bag) as reader:
        latched_offer = reader.topics["/test/latched"].offered_qos_profiles[0]
        assert latched_offer.durability.name == "TRANSIENT_LOCAL"
        assert reader.topics["/speech/syllables"].offered_qos_profiles[0].reliability.name == "RELIABLE"
        assert abs(reader.start_time_ns * 1e-9 - time.time()) < 60  # receive time on the node (wall) clock


def test_recorder_refuses_to_overwrite_an_existing_bag(tmp_path: Path) -> None:
    (tmp_path / "run").mkdir()
    (tmp_path / "run" / "metadata.yaml").write_text("kept")
    code, output = wait_exit(start_node(RECORDER, f"output:={tmp_path / 'run'}"))
    assert code == 2
    assert f"{tmp_path / 'run'} already exists" in output and "overwrite" in output
    assert (tmp_path / "run" / "metadata.yaml").read_text() == "kept"


def test_player_reports_a_missing_or_corrupt_bag_by_path(tmp_path: Path) -> None:
    code, output = wait_exit(start_node(PLAYER, f"bag:={tmp_path / 'absent'}"))
    assert code == 2 and f"{tmp_path / 'absent'}: no such file" in output, output
    (tmp_path / "broken").mkdir()
    (tmp_path / "broken" / "metadata.yaml").write_text("rosbag2_bagfile_information: {version: 9}\n")
    code, output = wait_exit(start_node(PLAYER, f"bag:={tmp_path / 'broken'}"))
    assert code == 2 and str(tmp_path / "broken") in output and "cannot be read" in output, output


@pytest.fixture(scope="module")
def spaced_bag(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """N_MESSAGES syllables 50 ms apart from t = 1000 s, plus one latched string."""
    path = tmp_path_factory.mktemp("bags") / "spaced"
    with BagWriter(path) as bag:
        bag.add_topic("/speech/syllables", SYLLABLE, [make_qos("reliable", "volatile", 100)])
        bag.add_topic("/test/latched", "std_msgs/msg/String", [make_qos("reliable", "transient_local", 1)])
        bag.write("/test/latched", 1000 * 10**9, serialize_message(String(data="latched")))
        for k in range(N_MESSAGES):
            stamp_ns = 1000 * 10**9 + round(k * INTERVAL_S * 1e9)
            bag.write("/speech/syllables", stamp_ns, serialize_message(SyllableProsody(seq=k)))
    return path


def _replay(node: Node, bag: Path, topic: str, *parameters: str) -> tuple[list[tuple[float, bytes]], list[float],
                                                                           str]:
    """Play ``bag``; returns (arrival monotonic s, bytes) on ``topic``, /clock values (s), player output."""
    arrivals: list[tuple[float, bytes]] = []
    clock: list[float] = []
    reliable = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
    subscription = node.create_subscription(SyllableProsody, topic, lambda data: arrivals.append(
        (time.monotonic(), data)), reliable, raw=True)
    clock_subscription = node.create_subscription(Clock, "/clock", lambda m: clock.append(
        m.clock.sec + m.clock.nanosec * 1e-9), reliable)
    player = start_node(PLAYER, f"bag:={bag}", "wait_for_subscribers:=1", "start_delay_s:=0.2",
                        "topics:=['/speech/syllables']", *parameters)
    try:
        spin_until(node, lambda: len(arrivals) >= N_MESSAGES or player.poll() is not None, 20.0)
        spin_until(node, lambda: False, 0.2)
    finally:
        code, output = wait_exit(player)  # exit_when_done: it ends by itself after the last message
        node.destroy_subscription(subscription)
        node.destroy_subscription(clock_subscription)
    assert code == 0, output
    return arrivals, clock, output


def test_replay_at_rate_one_keeps_the_recorded_intervals(node: Node, spaced_bag: Path) -> None:
    arrivals, clock, output = _replay(node, spaced_bag, "/speech/syllables", "rate:=1.0")
    assert len(arrivals) == N_MESSAGES, output
    with BagReader(spaced_bag) as bag:
        recorded = [m.data for m in bag.messages(["/speech/syllables"])]
    seqs = [deserialize_message(data, SyllableProsody).seq for _, data in arrivals]
    assert seqs == list(range(N_MESSAGES))
    # the same bytes, in order (DDS pads a payload to a multiple of 4 bytes on the way)
    assert [data[: len(r)] for (_, data), r in zip(arrivals, recorded, strict=True)] == recorded
    assert all(set(data[len(r):]) <= {0} and len(data) - len(r) < 4 for (_, data), r in zip(arrivals, recorded,
                                                                                          strict=True))
    intervals = np.diff([t for t, _ in arrivals])
    span = arrivals[-1][0] - arrivals[0][0]
    assert span == pytest.approx((N_MESSAGES - 1) * INTERVAL_S, rel=0.25)
    assert np.median(intervals) == pytest.approx(INTERVAL_S, rel=0.3)
    assert clock == []  # publish_clock is off by default
    assert "timing error over 12 messages" in output


def test_replay_at_rate_four_with_clock_and_remap(node: Node, spaced_bag: Path) -> None:
    arrivals, clock, output = _replay(node, spaced_bag, "/replayed/syllables", "rate:=4.0", "publish_clock:=true",
                                      "remap:=['/speech/syllables:=/replayed/syllables']")
    assert len(arrivals) == N_MESSAGES, output
    span = arrivals[-1][0] - arrivals[0][0]
    assert span == pytest.approx((N_MESSAGES - 1) * INTERVAL_S / 4, rel=0.35, abs=0.01)
    # /clock runs on the bag's time axis, never backwards, and covers the replayed messages
    assert clock, output
    assert np.all(np.diff(clock) >= 0)
    assert clock[0] == pytest.approx(1000.0, abs=1e-6)
    assert clock[-1] == pytest.approx(1000.0 + (N_MESSAGES - 1) * INTERVAL_S, abs=1e-6)


def test_replay_restores_transient_local_for_late_subscribers(node: Node, spaced_bag: Path) -> None:
    player = start_node(PLAYER, f"bag:={spaced_bag}", "topics:=['/test/latched']",
                        "exit_when_done:=false", "start_delay_s:=0.0", "wait_for_subscribers:=0")
    latched: list[str] = []
    try:
        # the player publishes right after creating its publishers (start_delay_s 0): once the publisher
        # is in the graph and a moment has passed, the message is out and this subscriber joins late
        assert spin_until(node, lambda: bool(node.get_publishers_info_by_topic("/test/latched")), 15.0)
        spin_until(node, lambda: False, 1.0)
        offers = node.get_publishers_info_by_topic("/test/latched")
        assert [o.qos_profile.durability for o in offers] == [DurabilityPolicy.TRANSIENT_LOCAL]
        late = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
        subscription = node.create_subscription(String, "/test/latched", lambda m: latched.append(m.data), late)
        spin_until(node, lambda: bool(latched), 5.0)
        node.destroy_subscription(subscription)
    finally:
        code, output = stop_node(player)
    assert latched == ["latched"], output
    assert code == 0, output


def test_start_paused_waits_for_resume_service(node: Node, spaced_bag: Path) -> None:
    """... and, while paused, refuses bad parameter sets and keeps serving."""
    from std_srvs.srv import Trigger

    arrivals: list[int] = []
    subscription = node.create_subscription(SyllableProsody, "/speech/syllables", lambda m: arrivals.append(m.seq),
                                            QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE))
    resume = node.create_client(Trigger, "/bag_player/resume")
    player = start_node(PLAYER, f"bag:={spaced_bag}", "topics:=['/speech/syllables']", "start_paused:=true",
                        "start_delay_s:=0.0", "rate:=0.0", "lop:=true")
    try:
        assert resume.wait_for_service(timeout_sec=15.0), "no ~/resume service"
        check_parameter_sets(node, node, "bag_player", refused=[
            ("clock_rate_hz", 0.5, "out of range"),
            ("wait_timeout_s", "soon", "parameter 'wait_timeout_s': expected a number in [0, 3600] s, got a string "
                                       "'soon'"),
            ("rate", 2.0, "read-only"),
            ("lop", True, "lop"),
        ], accepted=("clock_rate_hz", 50.0))
        assert arrivals == []  # paused: nothing published yet
        assert answer(node, lambda: resume.call_async(Trigger.Request()), "~/resume").success
        spin_until(node, lambda: len(arrivals) >= N_MESSAGES, 10.0)
    finally:
        code, output = wait_exit(player)
        node.destroy_subscription(subscription)
        node.destroy_client(resume)
    assert arrivals == list(range(N_MESSAGES)), output
    assert code == 0, output
    assert "unknown parameter 'lop' (value True) ignored; did you mean 'loop'?" in output


def test_loop_repeats_the_bag_and_clock_keeps_increasing(node: Node, spaced_bag: Path) -> None:
    seqs: list[int] = []
    clock: list[float] = []
    reliable = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
    subscription = node.create_subscription(SyllableProsody, "/speech/syllables", lambda m: seqs.append(m.seq),
                                            reliable)
    clock_subscription = node.create_subscription(Clock, "/clock", lambda m: clock.append(
        m.clock.sec + m.clock.nanosec * 1e-9), reliable)
    player = start_node(PLAYER, f"bag:={spaced_bag}", "topics:=['/speech/syllables']", "loop:=true",
                        "rate:=4.0", "publish_clock:=true", "wait_for_subscribers:=1", "start_delay_s:=0.0")
    try:
        spin_until(node, lambda: len(seqs) >= 2 * N_MESSAGES + 1, 15.0)
    finally:
        code, output = stop_node(player)
        node.destroy_subscription(subscription)
        node.destroy_subscription(clock_subscription)
    assert code == 0, output
    assert seqs[: 2 * N_MESSAGES + 1] == [*range(N_MESSAGES), *range(N_MESSAGES), 0]
    assert np.all(np.diff(clock) >= 0)
    # the second pass is shifted by the bag's duration plus one mean interval
    assert clock[-1] > 1000.0 + 2 * (N_MESSAGES - 1) * INTERVAL_S


def test_recording_a_fast_replay_under_sim_time_keeps_bag_time(node: Node, spaced_bag: Path, tmp_path: Path) -> None:
    """player (rate 4, /clock) -> recorder with use_sim_time: the new bag is on the original time axis."""
    rerecorded = tmp_path / "rerecorded"
    recorder = start_node(RECORDER, f"output:={rerecorded}", "use_sim_time:=true", "discovery_period_s:=0.2",
                          "pipeline_topics:=false", "topics:=['/speech/syllables']")
    try:
        # the recorder is up before the player: it must discover the player's publisher on its timer while
        # no /clock exists yet (the player publishes /clock only once its subscribers are there)
        assert spin_until(node, lambda: "bag_recorder" in node.get_node_names(), 15.0)
        code, output = wait_exit(start_node(PLAYER, f"bag:={spaced_bag}", "rate:=4.0", "publish_clock:=true",
                                            "wait_for_subscribers:=1", "topics:=['/speech/syllables']"))
        assert code == 0, output
        spin_until(node, lambda: False, 0.5)
    finally:
        recorder_code, recorder_output = stop_node(recorder)
    assert recorder_code == 0, recorder_output
    with BagReader(spaced_bag) as original, BagReader(rerecorded) as copy:
        before = [(m.timestamp_ns, m.data) for m in original.messages(["/speech/syllables"])]
        after = [(m.timestamp_ns, m.data) for m in copy.messages(["/speech/syllables"])]
    assert [data[: len(b)] for (_, data), (_, b) in zip(after, before, strict=True)] == [b for _, b in before]
    error_ms = (np.array([t for t, _ in after]) - np.array([t for t, _ in before])) * 1e-6
    # /clock goes out just before each message, but the recorder's executor may take a message before the
    # /clock that preceded it: the stamp is then an earlier reading, one clock tick (40 ms of bag time) or,
    # on a loaded machine, a message interval or two (54 ms measured beside two CPU hogs). A wrong axis is
    # far off: wall time by years, the rate-4 replay's compressed time by 37.5 ms more per message (410 ms).
    assert np.all(np.abs(error_ms) < 3 * INTERVAL_S * 1e3), error_ms
    assert np.median(np.abs(error_ms)) < 45.0, error_ms
    assert abs(np.polyfit(np.arange(error_ms.size), error_ms, 1)[0]) < 20.0, error_ms  # no drift per message


def test_recorder_parameter_sets_are_checked_and_it_keeps_recording(node: Node, tmp_path: Path) -> None:
    syllables = node.create_publisher(SyllableProsody, "/speech/syllables",
                                      QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE))
    bag = tmp_path / "run"
    recorder = start_node(RECORDER, f"output:={bag}", "discovery_period_s:=0.2")
    try:
        check_parameter_sets(node, node, "bag_recorder", refused=[
            ("discovery_period_s", 0.0, "out of range"),
            ("discovery_period_s", "fast", "got a string 'fast'"),
            ("storage", "rosbag1", "read-only"),
            ("outptu", "elsewhere", "outptu"),
        ], accepted=("discovery_period_s", 0.5))
        assert spin_until(node, lambda: syllables.get_subscription_count() >= 1, 15.0), "recorder did not subscribe"
        for k in range(N_MESSAGES):
            syllables.publish(SyllableProsody(seq=k))
        spin_until(node, lambda: False, 1.5)  # nothing tells when the recorder has taken them
    finally:
        code, output = stop_node(recorder)
        node.destroy_publisher(syllables)
    assert code == 0, output
    assert f"/speech/syllables: {N_MESSAGES}" in output
