"""bag_recorder: the frame channel and the writing side (ROS-free), BagRecorder in-process (parameters,
frames), and the recorder as a process (stopped while its ROS process is stuck; killed)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest
from mcap.exceptions import EndOfFile
from mcap.reader import make_reader

from gesture_bag.bag_io import BagReader, BagWriter, make_qos
from gesture_bag.recording import (
    MESSAGE,
    OPEN,
    TOPIC,
    ChannelError,
    FrameDecoder,
    RecordingSession,
    encode,
    encode_message,
    encode_open,
    encode_topic,
    open_settings,
    qos_from_json,
    qos_to_json,
)

STRING = "std_msgs/msg/String"
CDR_HELLO = b"\x00\x01\x00\x00\x06\x00\x00\x00hello\x00"  # std_msgs/String "hello", little-endian CDR


# ----- ROS-free: frames and the writing side -----------------------------------------------------------

def test_frames_decode_whatever_way_the_pipe_splits_the_bytes() -> None:
    offers = [make_qos("reliable", "transient_local", 1), make_qos("best_effort", "volatile", 10)]
    stream = (encode_open("/tmp/bag", "mcap", True) + encode_topic("/chatter", STRING, offers)
              + encode_message("/chatter", 5_000_000_000, CDR_HELLO) + encode_message("/chatter", 0, b""))
    for chunk in (1, 7, len(stream)):
        decoder = FrameDecoder()
        frames = [f for start in range(0, len(stream), chunk) for f in decoder.feed(stream[start:start + chunk])]
        assert [(f.kind, f.name, f.stamp_ns) for f in frames] == [
            (OPEN, "", 0), (TOPIC, "/chatter", 0), (MESSAGE, "/chatter", 5_000_000_000), (MESSAGE, "/chatter", 0)]
        assert frames[2].payload == CDR_HELLO and decoder.pending_bytes == 0
        assert open_settings(frames[0]) == ("/tmp/bag", "mcap", True)
    assert [qos_from_json(qos_to_json(q)) for q in offers] == offers


def test_a_corrupt_channel_is_named() -> None:
    with pytest.raises(ChannelError, match="frame kind 9"):
        FrameDecoder().feed(encode(9, "/x", 0, b""))
    with pytest.raises(ChannelError, match="QoS record"):
        qos_from_json([1, 2])


def test_messages_before_the_sim_clock_are_held_and_stamped_with_its_first_reading(tmp_path: Path) -> None:
    errors: list[str] = []
    with BagWriter(tmp_path / "bag") as writer:
        session = RecordingSession(writer, on_error=errors.append)
        for frame in FrameDecoder().feed(encode_topic("/x", STRING, [make_qos()])
                                         + encode_message("/x", 0, CDR_HELLO)  # sim time, no /clock yet
                                         + encode_message("/x", 5_000_000_000, CDR_HELLO)
                                         + encode_message("/x", 5_100_000_000, CDR_HELLO)):
            session.handle(frame)
        assert session.close() == {"/x": 3}
    assert errors == []
    with BagReader(tmp_path / "bag") as bag:
        assert [m.timestamp_ns for m in bag.messages()] == [5_000_000_000, 5_000_000_000, 5_100_000_000]
        assert bag.start_time_ns == 5_000_000_000


def test_a_topic_the_bag_refuses_is_reported_once_and_its_messages_dropped(tmp_path: Path) -> None:
    errors: list[str] = []
    with BagWriter(tmp_path / "bag") as writer:
        session = RecordingSession(writer, on_error=errors.append)
        session.add_topic("/x", STRING, [])
        session.add_topic("/y", "missing_msgs/msg/Nothing", [])  # no definition for the bag
        session.write("/x", 1, CDR_HELLO)
        session.write("/y", 2, CDR_HELLO)
        assert session.close() == {"/x": 1}
    assert len(errors) == 1 and "not recording /y" in errors[0] and "missing_msgs/msg/Nothing" in errors[0]


# ----- BagRecorder in-process (no bag: it only queues frames) ------------------------------------------

rclpy = pytest.importorskip("rclpy")
from rclpy.parameter import Parameter  # noqa: E402
from rclpy.serialization import serialize_message  # noqa: E402
from std_msgs.msg import String  # noqa: E402

from gesture_bag.recorder_node import BagRecorder  # noqa: E402
from gesture_ros.parameters import ParameterError  # noqa: E402


@pytest.fixture(scope="module")
def ros_context() -> Iterator[None]:
    rclpy.init()
    yield
    rclpy.try_shutdown()


def recorder(**parameters: object) -> BagRecorder:
    return BagRecorder(parameter_overrides=[Parameter(name, value=value) for name, value in parameters.items()])


@pytest.mark.ros
def test_bad_parameters_are_named(ros_context: None, tmp_path: Path) -> None:
    with pytest.raises(ParameterError, match="'storage'"):
        recorder(output=str(tmp_path / "a"), storage="rosbag1")
    with pytest.raises(ParameterError, match="'discovery_period_s'"):
        recorder(output=str(tmp_path / "b"), discovery_period_s=0.0)
    assert not (tmp_path / "a").exists() and not (tmp_path / "b").exists()


@pytest.mark.ros
def test_frames_start_with_the_bag_settings_and_messages_stop_at_closing(
        ros_context: None, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    node = BagRecorder(namespace="/robot", parameter_overrides=[Parameter("topics", value=["speech/raw", "/abs"])])
    try:
        assert {"/robot/speech/raw", "/abs", "/speech/syllables"} <= node.wanted_topics
        node.record("/abs", serialize_message(String(data="kept")), 7)
        node.closing = True
        node.record("/abs", serialize_message(String(data="dropped")), 8)
        stream = b""
        while not node.frames.empty():
            stream += node.frames.get_nowait()
    finally:
        node.destroy_node()
    frames = FrameDecoder().feed(stream)
    output, storage, overwrite = open_settings(frames[0])
    assert Path(output) == tmp_path / Path(output).name and Path(output).name.startswith("rosbag2_")
    assert (storage, overwrite) == ("mcap", False)
    assert [(f.kind, f.name, f.stamp_ns) for f in frames[1:]] == [(MESSAGE, "/abs", 7)]
    assert not Path(output).exists()  # the bag belongs to the bag process


# ----- the recorder as a process (its own processes, over DDS) -----------------------------------------

# the recorder's main(); in its ROS process (``ROS_PROCESS``), once 300 messages are received, the discovery
# poll gets stuck for a minute in a C call that keeps the GIL (libc sleep through ctypes.PyDLL), as rclpy's
# graph queries and entity creation keep it: no Python thread of that process runs, signal handlers included.
# The patch is also applied in the first process, which is the ROS process of a one-process recorder.
# The stuck callback first touches the file named by STUCK_MARKER, so the test knows when it is stuck.
_STUCK_PATCH = """
import ctypes, os, pathlib, sys
from gesture_bag import recorder_node
received = [0]
record, discover = recorder_node.BagRecorder.record, recorder_node.BagRecorder.discover
def counting_record(self, *args):
    received[0] += 1
    record(self, *args)
def stuck_discover(self):
    if received[0] >= 300:
        print("discovery stuck", flush=True)
        pathlib.Path(os.environ["STUCK_MARKER"]).touch()
        ctypes.PyDLL(None).sleep(60)
    discover(self)
recorder_node.BagRecorder.record, recorder_node.BagRecorder.discover = counting_record, stuck_discover
"""
_STUCK_RECORDER = _STUCK_PATCH + f"""
recorder_node.ROS_PROCESS = ["-c", {_STUCK_PATCH + "sys.exit(recorder_node.main())"!r}]
sys.exit(recorder_node.main())
"""

# The traffic comes from a process of its own: the test process never holds a DDS writer whose reader is
# killed (a Fast DDS writer destroyed after its matched reader died segfaulted pytest once), and a
# starved test process cannot slow the topic down.
_PUBLISHER = """
import rclpy
from std_msgs.msg import String
rclpy.init()
node = rclpy.create_node("recorder_test_traffic")
publisher = node.create_publisher(String, "/test/fast", 100)
count = 0
while rclpy.ok():  # until the test kills it
    publisher.publish(String(data=f"message {count:06d} " + "x" * 150))
    count += 1
    rclpy.spin_once(node, timeout_sec=0.001)
"""


def _start_recorder(bag: Path, code: str, env: dict[str, str] | None = None) -> subprocess.Popen[str]:
    arguments = [sys.executable, "-c", code, "--ros-args", "-p", f"output:={bag}", "-p", "pipeline_topics:=false",
                 "-p", "topics:=['/test/fast']", "-p", "discovery_period_s:=0.2"]
    # its own process group, so that whatever it leaves behind can be killed after the test
    return subprocess.Popen(arguments, env={**os.environ, **(env or {})}, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, start_new_session=True)


@pytest.fixture
def traffic() -> Iterator[subprocess.Popen[str]]:
    """About 1 kHz of 160-byte String messages on /test/fast, from another process, for the whole test."""
    process = subprocess.Popen([sys.executable, "-c", _PUBLISHER], env=os.environ.copy(),
                               stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    yield process
    process.kill()
    process.wait()


def _kill_group(process: subprocess.Popen[str]) -> str:
    """Kill the recorder's process group (the ROS process too); its output."""
    try:
        os.killpg(process.pid, signal.SIGKILL)
    except ProcessLookupError:
        pass
    output, _ = process.communicate()
    return output


def _group_members(group: int) -> list[int]:
    """Live (not zombie) processes of process group ``group``, from /proc."""
    members = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except (OSError, IndexError):
            continue  # ended meanwhile
        if fields[0] != "Z" and int(fields[2]) == group:
            members.append(int(stat.parent.name))
    return members


def _wait_until(condition: Callable[[], bool], timeout_s: float) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if condition():
            return True
        time.sleep(0.01)
    return condition()


@pytest.mark.ros
@pytest.mark.slow
def test_sigterm_finishes_the_bag_while_the_ros_side_is_stuck_holding_the_gil(
        traffic: subprocess.Popen[str], tmp_path: Path) -> None:
    """A recorder whose callback is stuck in a GIL-holding C call still closes its bag and exits 0."""
    bag, marker = tmp_path / "stuck", tmp_path / "stuck.marker"
    process = _start_recorder(bag, _STUCK_RECORDER, {"STUCK_MARKER": str(marker)})
    try:
        # 300 messages received, then discovery sticks (60 s generous: start-up and matching on a loaded machine)
        stuck = _wait_until(lambda: marker.exists() or process.poll() is not None, 60.0)
        process.send_signal(signal.SIGTERM)
        exited = _wait_until(lambda: process.poll() is not None, 30.0)  # the topic stays busy meanwhile
    finally:
        output = _kill_group(process)
    assert stuck and marker.exists(), f"the recorder never got stuck:\n{output}"
    assert exited and process.returncode == 0, f"exit {process.returncode}: {output}"
    assert "Traceback" not in output, output
    with (bag / "stuck.mcap").open("rb") as file:
        assert make_reader(file).get_summary() is not None  # the footer and summary are written
    with BagReader(bag) as reader:
        messages = list(reader.messages())
    # what the ROS process sent before it got stuck (its last few ms of messages may be lost with it)
    assert len(messages) >= 200 and {m.topic for m in messages} == {"/test/fast"}


@pytest.mark.ros
@pytest.mark.slow
def test_a_killed_recorder_leaves_its_flushed_messages_readable(traffic: subprocess.Popen[str],
                                                                 tmp_path: Path) -> None:
    """SIGKILL: no summary, no metadata.yaml, but every chunk flushed before is complete and readable."""
    from mcap.records import Message
    from mcap.stream_reader import StreamReader

    bag = tmp_path / "killed"
    process = _start_recorder(bag, "import sys; from gesture_bag import recorder_node; sys.exit(recorder_node.main())")
    try:
        # until 60 kB (300+ messages, far less than rosbags' 1 MiB chunk) are in the file: only flushes put them there
        mcap_file = bag / "killed.mcap"
        flushed = _wait_until(lambda: mcap_file.is_file() and mcap_file.stat().st_size > 60_000, 60.0)
        process.kill()  # the bag process only: its ROS process dies with it
        process.wait()
        ros_process_gone = _wait_until(lambda: not _group_members(process.pid), 10.0)
    finally:
        output = _kill_group(process)
    assert flushed, f"the recorder did not flush its messages to the file:\n{output}"
    assert ros_process_gone, "the ROS process outlived the killed recorder"
    recovered = []
    with (bag / "killed.mcap").open("rb") as file:
        try:
            for record in StreamReader(file, skip_magic=False, emit_chunks=False).records:
                if isinstance(record, Message):
                    recovered.append(record)
        except EndOfFile:  # the file ends where the recorder died (no footer)
            pass
    assert len(recovered) > 200
    assert bytes(recovered[0].data).find(b"message ") >= 0
