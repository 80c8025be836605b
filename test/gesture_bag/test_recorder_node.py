"""BagRecorder in-process (parameters, held messages under sim time, closing) and as a process (stop, kill)."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest
from mcap.exceptions import EndOfFile

rclpy = pytest.importorskip("rclpy")
from rclpy.parameter import Parameter  # noqa: E402
from rclpy.serialization import serialize_message  # noqa: E402
from std_msgs.msg import String  # noqa: E402

from gesture_bag.bag_io import BagReader  # noqa: E402
from gesture_bag.recorder_node import FLUSH_PERIOD_S, BagRecorder  # noqa: E402
from gesture_bag.ros_conversions import NodeParameterError  # noqa: E402

pytestmark = pytest.mark.ros


@pytest.fixture(scope="module", autouse=True)
def ros_context() -> Iterator[None]:
    rclpy.init()
    yield
    rclpy.try_shutdown()


def recorder(**parameters: object) -> BagRecorder:
    return BagRecorder(parameter_overrides=[Parameter(name, value=value) for name, value in parameters.items()])


def test_messages_before_the_sim_clock_are_held_and_stamped_with_its_first_reading(tmp_path: Path) -> None:
    node = recorder(output=str(tmp_path / "bag"), pipeline_topics=False, topics=["/x"])
    try:
        node.writer.add_topic("/x", "std_msgs/msg/String")
        node.record("/x", serialize_message(String(data="early")), 0)  # sim time, no /clock yet
        node.record("/x", serialize_message(String(data="first clocked")), 5_000_000_000)
        node.record("/x", serialize_message(String(data="later")), 5_100_000_000)
        assert node.close() == {"/x": 3}
    finally:
        node.destroy_node()
    with BagReader(tmp_path / "bag") as bag:
        assert [m.timestamp_ns for m in bag.messages()] == [5_000_000_000, 5_000_000_000, 5_100_000_000]
        assert bag.start_time_ns == 5_000_000_000


def test_bad_parameters_are_named(tmp_path: Path) -> None:
    with pytest.raises(NodeParameterError, match="'storage'"):
        recorder(output=str(tmp_path / "a"), storage="rosbag1")
    with pytest.raises(NodeParameterError, match="'discovery_period_s'"):
        recorder(output=str(tmp_path / "b"), discovery_period_s=0.0)
    assert not (tmp_path / "a").exists() and not (tmp_path / "b").exists()


def test_default_output_name_and_relative_topics(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    node = BagRecorder(namespace="/robot", parameter_overrides=[Parameter("topics", value=["speech/raw", "/abs"])])
    try:
        assert Path(node.writer.path).name.startswith("rosbag2_")
        assert {"/robot/speech/raw", "/abs", "/speech/syllables"} <= node.wanted_topics
    finally:
        node.close()
        node.destroy_node()
    assert (tmp_path / node.writer.path / "metadata.yaml").is_file()


# ----- killing the recorder process (its own process, over DDS) ----------------------------------------


def _start_recorder(bag: Path) -> subprocess.Popen[str]:
    code = "import sys; from gesture_bag import recorder_node; sys.exit(recorder_node.main())"
    arguments = [sys.executable, "-c", code, "--ros-args", "-p", f"output:={bag}", "-p", "pipeline_topics:=false",
                 "-p", "topics:=['/test/fast']", "-p", "discovery_period_s:=0.2"]
    return subprocess.Popen(arguments, env=os.environ.copy(), stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            text=True)


def _publish_until(publisher: Any, node: Any, condition: Callable[[], bool], timeout_s: float) -> bool:
    """Publish on ``publisher`` at about 1 kHz until ``condition()`` (False after ``timeout_s``)."""
    deadline = time.monotonic() + timeout_s
    count = 0
    while time.monotonic() < deadline:
        publisher.publish(String(data=f"message {count:06d} " + "x" * 150))
        count += 1
        rclpy.spin_once(node, timeout_sec=0.001)
        if condition():
            return True
    return False


@pytest.mark.slow
def test_a_killed_recorder_leaves_its_flushed_messages_readable(tmp_path: Path) -> None:
    """SIGKILL: no summary, no metadata.yaml, but every chunk flushed before is complete and readable."""
    from mcap.records import Message
    from mcap.stream_reader import StreamReader

    node = rclpy.create_node("recorder_kill_test")
    publisher = node.create_publisher(String, "/test/fast", 100)
    bag = tmp_path / "killed"
    process = _start_recorder(bag)
    try:
        assert _publish_until(publisher, node, lambda: publisher.get_subscription_count() >= 1, 20.0)
        _publish_until(publisher, node, lambda: False, 1.0 + 2 * FLUSH_PERIOD_S)  # ~0.5 MB: less than a chunk
    finally:
        process.kill()
        process.communicate()
        node.destroy_node()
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
